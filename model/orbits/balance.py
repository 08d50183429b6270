"""Harmonic balance of a synchronous periodic orbit, with alternating frequency-time evaluation.

The unknowns are the Fourier coefficients of the channels ``z``
(:mod:`relev.model.orbits.linear`). The residual is ``Z - G W(Z) - E``
(:mod:`relev.model.orbits.harmonic_balance`): the nonlinear inputs ``W`` are
found by sampling ``z`` over one revolution, evaluating the laws at each
sample (:mod:`relev.model.orbits.nonlinear`) and projecting back; their
Jacobian comes the same way, so Newton's method converges quadratically.

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> rig, _, sm = load_models()
>>> problem = OrbitProblem(sm, harmonics=3)
>>> orbit = problem.solve(1000.0, 5e-3)
>>> orbit.converged, orbit.in_contact
(True, False)
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from relev.model.orbits.harmonic_balance import HarmonicBalance, PeriodicSolution
from relev.model.orbits.harmonics import FourierBasis, complex_block
from relev.model.orbits.linear import Channels, HarmonicSystem
from relev.model.orbits.nonlinear import NonlinearLaws
from relev.model.simulation.assembly import SimModel
from relev.model.unbalance import Unbalance

MAP_PHASES_DEG = (10.0, 0.0, -10.0)
"""Disks 1 and 3 turned by +10 / -10 deg, as in ``relev map`` and the case files."""


def unit_unbalance(sm: SimModel, phases_deg: tuple[float, ...] = MAP_PHASES_DEG) -> Unbalance:
    """1 kg at each disk, at ``phases_deg``: the orbit problems scale it by the mass per disk."""
    names = [d.name for d in sm.rig.disks]
    if len(phases_deg) != len(names):
        raise ValueError(f"{len(phases_deg)} phases for {len(names)} disks {names}")
    return Unbalance.on_disks(sm.rig, {n: 1.0 for n in names}, dict(zip(names, phases_deg)))


@dataclass
class Orbit(PeriodicSolution):
    """A periodic orbit of the rotor: coefficients ``coef`` (``n_z x n_coef``, SI) at ``speed_rad_s`` and
    ``mass_kg`` per disk (the channels of :class:`relev.model.orbits.linear.Channels`)."""

    stability: dict[str, Any] | None = None

    def tdb_radius_m(self, n: int = 256) -> np.ndarray:
        """Largest rotor-to-ring distance (m) at each TDB over the revolution."""
        z = self.samples(n)
        g = z[self.problem.channels.gap]
        return np.hypot(g[0::2], g[1::2]).max(axis=1)

    def contact_force_N(self, n: int = 256) -> np.ndarray:
        """``(n_tdb, n)`` normal contact force (N) over the revolution."""
        return self.problem.laws(self.speed_rad_s).contact_forces(self.samples(n))

    @property
    def in_contact(self) -> bool:
        return bool(np.max(self.contact_force_N(64)) > 0.0)

    def summary(self) -> dict[str, Any]:
        f = self.contact_force_N()
        z = self.samples()
        ch = self.problem.channels
        i0 = self.problem.sm.rig.amb.bias_current_a
        names = self.problem.sm.tdb_names
        out: dict[str, Any] = {
            "speed_rad_s": self.speed_rad_s,
            "mass_kg": self.mass_kg,
            "converged": self.converged,
            "residual": self.residual,
            "tdb": {
                n: {
                    "max_radius_m": float(r),
                    "max_contact_force_N": float(f[j].max()),
                    "mean_contact_force_N": float(f[j].mean()),
                    "contact_fraction": float(np.mean(f[j] > 0)),
                }
                for j, (n, r) in enumerate(zip(names, self.tdb_radius_m()))
            },
            "max_amb_displacement_m": float(np.abs(z[ch.x]).max()),
            "saturated_fraction": float(np.mean(np.abs(z[ch.u]) > i0)),
        }
        if self.stability is not None:
            out["stability"] = self.stability
        return out


class OrbitProblem(HarmonicBalance):
    """Synchronous orbits of the simulator's model at any speed and unbalance mass.

    Parameters
    ----------
    sm
        The simulator's model.
    harmonics
        Highest harmonic of the running speed kept.
    samples
        Samples per revolution of the frequency-time evaluation (default ``8 H``, at least 32).
    phases_deg
        Phase of each disk's mass (the masses are equal).
    gravity
        Include the weights.
    unbalance
        An unbalance of any distribution instead of equal masses at
        ``phases_deg``: the orbits' mass parameter then scales it (1: as given).
    """

    def __init__(
        self,
        sm: SimModel,
        harmonics: int = 5,
        samples: int | None = None,
        phases_deg: tuple[float, ...] = MAP_PHASES_DEG,
        gravity: bool = True,
        unbalance: Unbalance | None = None,
    ) -> None:
        self.channels = Channels(sm.n_axes, sm.n_tdb)
        super().__init__(FourierBasis(harmonics, samples or max(32, 8 * harmonics)), self.channels.scale())
        self.sm = sm
        self.unbalance = unit_unbalance(sm, phases_deg) if unbalance is None else unbalance
        self.phases_deg = tuple(phases_deg)
        self.gravity = gravity
        self._systems: dict[float, tuple[HarmonicSystem, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._laws: dict[tuple[float, float], NonlinearLaws] = {}
        self.contact_softening = 1.0
        """The contact's penetration factor (1: the physical law; 0: no contact, as grazing is solved)."""

    def _system(self, speed_rad_s: float) -> tuple[HarmonicSystem, np.ndarray, np.ndarray, np.ndarray]:
        """The harmonic system, its real gain, and the unbalance and gravity responses as real coefficients."""
        key = float(speed_rad_s)
        if key not in self._systems:
            if len(self._systems) > 64:
                self._systems.clear()
            hs = HarmonicSystem.build(self.sm, key, self.basis.harmonics, self.unbalance, self.gravity)
            unb = self.basis.from_complex(hs.unbalance.T)
            grav = self.basis.from_complex(hs.gravity.T)
            self._systems[key] = (hs, self._real_gain(hs), unb, grav)
        return self._systems[key]

    def gain(self, speed_rad_s: float) -> np.ndarray:
        return self._system(speed_rad_s)[1]

    def harmonic_system(self, speed_rad_s: float) -> HarmonicSystem:
        """The linear part at ``speed_rad_s`` (rad/s), with the whole mechanical state behind it."""
        return self._system(speed_rad_s)[0]

    def portable_systems(self) -> dict[float, tuple[HarmonicSystem, np.ndarray, np.ndarray, np.ndarray]]:
        """The linear parts built so far, keyed by speed, detached from the model: for another process
        working on the same model to :meth:`adopt_systems` instead of building them again."""
        return {w: (replace(hs, sm=None), *rest) for w, (hs, *rest) in self._systems.items()}

    def adopt_systems(self, systems: dict[float, tuple[HarmonicSystem, np.ndarray, np.ndarray, np.ndarray]]) -> None:
        """Take the linear parts of :meth:`portable_systems` (made on this model) as built."""
        for w, (hs, *rest) in systems.items():
            self._systems.setdefault(w, (replace(hs, sm=self.sm), *rest))

    def laws(self, speed_rad_s: float) -> NonlinearLaws:
        key = (float(speed_rad_s), self.contact_softening)
        if key not in self._laws:
            if len(self._laws) > 64:
                self._laws.clear()
            self._laws[key] = NonlinearLaws.for_model(self.sm, key[0]).softened(key[1])
        return self._laws[key]

    def _real_gain(self, hs: HarmonicSystem) -> np.ndarray:
        """``(n_z n_coef, n_w n_coef)``: the linear part acting on real coefficients, channel-major."""
        nc, nz, nw = self.basis.n_coef, hs.n_z, hs.n_w
        g = np.zeros((nz, nc, nw, nc))
        g[:, 0, :, 0] = hs.gain[0].real
        for k in range(1, self.basis.harmonics + 1):
            blk = complex_block(hs.gain[k]).reshape(nz, 2, nw, 2)
            g[:, 2 * k - 1 : 2 * k + 1, :, 2 * k - 1 : 2 * k + 1] = blk
        return g.reshape(nz * nc, nw * nc)

    def external(self, speed_rad_s: float, mass_kg: float) -> tuple[np.ndarray, np.ndarray]:
        """Coefficients ``(n_z, n_coef)`` of the linear response to the unbalance and gravity,
        and their derivative in the mass per disk (per kg)."""
        _, _, unb, grav = self._system(speed_rad_s)
        return mass_kg * unb + grav, unb

    def orbit(
        self, y: np.ndarray, speed_rad_s: float, mass_kg: float, converged: bool, iterations: int, residual: float
    ) -> Orbit:
        c = (y * self.scale).reshape(self.n_z, self.basis.n_coef)
        return Orbit(float(speed_rad_s), float(mass_kg), c, converged, iterations, residual, self)
