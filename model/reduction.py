"""Modal reduction with static correction modes.

The basis keeps the modes of the rotor on its equivalent AMB springs below a
cutoff frequency and adds the static deflections under unit forces at the
AMB, TDB and disk stations (made mass-orthogonal to the kept modes). The
static modes carry the local flexibility at the stations that truncated modes
would lose, which matters most when a TDB contact stiffens a station.

The reduced model has the same interface as the full one
(:class:`relev.model.rotor.Rotor`), so every analysis runs on both.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> rig = load_rig()
>>> red = reduce_rotor(build_rotor(rig), rig)
>>> red.n_dof < 40
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from relev.model.rig import Rig
from relev.model.rotor import RotorModel


@dataclass(frozen=True)
class ReducedRotor:
    """Rotor in the reduced coordinates ``q = T p``.

    Attributes
    ----------
    T : ndarray, (n_full, n_red)
        Mass-orthonormal basis; columns are ordered by Ritz frequency.
    M, K, G, C : ndarray
        ``T' X T`` of the full matrices.
    ritz_frequencies_rad_s : ndarray
        Frequencies of the basis on the reference springs.
    n_modes, n_static : int
        Number of kept modes and of static correction vectors.
    """

    full: RotorModel
    T: np.ndarray
    M: np.ndarray
    K: np.ndarray
    G: np.ndarray
    C: np.ndarray
    ritz_frequencies_rad_s: np.ndarray
    n_modes: int
    n_static: int
    cutoff_rad_s: float

    @property
    def n_dof(self) -> int:
        return self.T.shape[1]

    @property
    def nodes_m(self) -> np.ndarray:
        return self.full.nodes_m

    @property
    def station_nodes(self) -> dict[str, int]:
        return self.full.station_nodes

    @property
    def expansion(self) -> np.ndarray:
        return self.T

    def circulatory(self) -> np.ndarray:
        return self.T.T @ self.full.circulatory() @ self.T

    def translation_map(self, station: str) -> np.ndarray:
        return self.full.translation_map(station) @ self.T

    def project(self, full: np.ndarray) -> np.ndarray:
        """Reduced coordinates ``T' M q`` of full-model displacements (or
        velocities, accelerations) ``q``: exact for ``q`` in the basis, since
        ``T`` is mass-orthonormal."""
        return self.T.T @ (self.full.M @ full)


def bearing_stations(rig: Rig) -> tuple[str, ...]:
    """The AMB and TDB stations, where the bearing and contact forces act:
    the static corrections of the OCP's rotor."""
    return tuple(f"amb_{s.name}" for s in rig.amb.stations) + tuple(f"tdb_{s.name}" for s in rig.tdb.stations)


def reduce_rotor(
    rotor: RotorModel,
    rig: Rig,
    cutoff_rad_s: float = 6000.0,
    stations: tuple[str, ...] | None = None,
) -> ReducedRotor:
    """Modes below ``cutoff_rad_s`` plus static correction at ``stations``.

    Parameters
    ----------
    rotor
        The full FE rotor.
    rig
        Supplies the reference AMB stiffness and the station names.
    cutoff_rad_s
        Modes of the rotor on ``k_me`` springs up to this frequency are kept.
    stations
        Stations whose static deflection shapes are added; default: every AMB,
        TDB and disk station.
    """
    st = tuple(rotor.station_nodes) if stations is None else stations
    s = np.vstack([rotor.translation_map(f"amb_{a.name}") for a in rig.amb.stations])
    k_ref = rotor.K + rig.amb.equivalent_stiffness_n_m * (s.T @ s)
    w2, phi = sla.eigh(k_ref, rotor.M)
    keep = w2 < cutoff_rad_s**2
    phi = phi[:, keep]
    if st:
        forces = np.vstack([rotor.translation_map(x) for x in st]).T
        psi = np.linalg.solve(k_ref, forces)
        psi -= phi @ (phi.T @ rotor.M @ psi)
    else:
        psi = np.zeros((rotor.n_dof, 0))
    basis = np.hstack([phi, psi])
    # Ritz step: M-orthonormal basis that diagonalises the reference stiffness.
    mr = basis.T @ rotor.M @ basis
    kr = basis.T @ k_ref @ basis
    w2r, vr = sla.eigh(kr, mr)
    t = basis @ vr
    return ReducedRotor(
        full=rotor,
        T=t,
        M=t.T @ rotor.M @ t,
        K=t.T @ rotor.K @ t,
        G=t.T @ rotor.G @ t,
        C=t.T @ rotor.C @ t,
        ritz_frequencies_rad_s=np.sqrt(np.maximum(w2r, 0.0)),
        n_modes=int(keep.sum()),
        n_static=psi.shape[1],
        cutoff_rad_s=cutoff_rad_s,
    )
