"""Assembly of the simulator's mechanical system and its nonlinear-force maps.

Mechanical coordinates are the rotor's (full FE by default) followed by
``(x, y)`` of each TDB moving mass. The TDB masses sit on their supports
``k_te, c_te`` whose base is the piston end; they meet the rotor only through
the contact force, which the kernel solves.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> rig = load_rig()
>>> sm = build_sim_model(rig, build_rotor(rig))
>>> sm.n, sm.n_axes, sm.n_tdb, sm.bandwidth(840.0, 1e-5)
(176, 4, 2, 7)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from relev.model.amb import axis_vectors
from relev.model.controller import actuator_rate_rad_s, controller_ss
from relev.model.linear_system import amb_axis_maps
from relev.model.rig import Rig
from relev.model.rotor import GRAVITY_M_S2, Rotor, RotorModel, build_rotor, gravity_load


@dataclass
class SimModel:
    """Matrices and maps of the simulated system (see module docstring)."""

    rig: Rig
    rotor: Rotor
    n_rotor: int
    n: int
    n_axes: int
    n_tdb: int
    mass: np.ndarray
    damping0: np.ndarray
    gyro: np.ndarray
    stiffness: np.ndarray
    circulatory: np.ndarray
    ymat: np.ndarray
    bnl: np.ndarray
    tdb_dofs: np.ndarray
    f_grav_rotor: np.ndarray
    f_grav: np.ndarray
    axis_amb: np.ndarray
    axis_tdb: np.ndarray
    out_rows: np.ndarray
    out_names: list[str]
    ctrl: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

    @property
    def tdb_names(self) -> list[str]:
        return [s.name for s in self.rig.tdb.stations]

    @property
    def axis_names(self) -> list[str]:
        return [f"{s.name}{a:+g}" for s in self.rig.amb.stations for a in self.rig.amb.axis_angles_from_vertical_deg]

    def damping(self, speed_rad_s: float) -> np.ndarray:
        return self.damping0 + speed_rad_s * self.gyro

    def stiffness_at(self, speed_rad_s: float) -> np.ndarray:
        return self.stiffness + speed_rad_s * self.circulatory

    def newmark_matrix(self, speed_rad_s: float, step_s: float) -> np.ndarray:
        return 4.0 / step_s**2 * self.mass + 2.0 / step_s * self.damping(speed_rad_s) + self.stiffness_at(speed_rad_s)

    def bandwidth(self, speed_rad_s: float, step_s: float) -> int:
        s = self.newmark_matrix(speed_rad_s, step_s)
        i, j = np.nonzero(np.abs(s) > 0.0)
        return int(np.max(np.abs(i - j)))

    def station_map(self, station: str) -> np.ndarray:
        """``(2, n)`` map of (u, v) at a rotor station in mechanical coordinates."""
        b = np.zeros((2, self.n))
        b[:, : self.n_rotor] = self.rotor.translation_map(station)
        return b


def build_sim_model(rig: Rig, rotor: Rotor) -> SimModel:
    """Assemble the mechanical system of ``rotor`` with the rig's TDBs.

    Parameters
    ----------
    rig
        The rig (:func:`relev.model.rig.load_rig`): AMB, TDB and contact data.
    rotor
        The FE rotor (:func:`relev.model.rotor.build_rotor`) or a reduced one.

    Returns
    -------
    SimModel
        Mass, damping and stiffness matrices (SI: kg, N s/m, N/m) of the rotor
        coordinates followed by the two translations (m) of each TDB ring, the
        output map (AMB axis displacements, rotor and ring positions at each
        TDB, m), the nonlinear-force map and the controller state space.
    """
    nr = rotor.n_dof
    tdbs = rig.tdb.stations
    nt = len(tdbs)
    n = nr + 2 * nt
    tp = rig.tdb

    def pad(a: np.ndarray, tdb_diag: float) -> np.ndarray:
        out = np.zeros((n, n))
        out[:nr, :nr] = a
        out[nr:, nr:] = tdb_diag * np.eye(2 * nt)
        return out

    mass = pad(rotor.M, tp.moving_mass_kg)
    damping0 = pad(rotor.C, tp.support_damping_n_s_m)
    gyro = pad(rotor.G, 0.0)
    stiffness = pad(rotor.K, tp.support_stiffness_n_m)
    circ = pad(rotor.circulatory(), 0.0)

    s_axes = amb_axis_maps(rotor, rig)
    na = s_axes.shape[0]
    ny = na + 4 * nt
    ymat = np.zeros((ny, n))
    ymat[:na, :nr] = s_axes
    tdb_dofs = np.zeros(2 * nt, dtype=np.int64)
    for j, st in enumerate(tdbs):
        ymat[na + 2 * j : na + 2 * j + 2, :nr] = rotor.translation_map(f"tdb_{st.name}")
        tdb_dofs[2 * j] = nr + 2 * j
        tdb_dofs[2 * j + 1] = nr + 2 * j + 1
        ymat[na + 2 * nt + 2 * j, nr + 2 * j] = 1.0
        ymat[na + 2 * nt + 2 * j + 1, nr + 2 * j + 1] = 1.0
    m = na + 2 * nt
    bnl = np.zeros((n, m))
    bnl[:, :na] = ymat[:na].T
    for j in range(nt):
        for d in range(2):
            bnl[:, na + 2 * j + d] = ymat[na + 2 * j + d] - ymat[na + 2 * nt + 2 * j + d]

    f_grav_rotor = gravity_load(rotor)
    f_grav = np.zeros(n)
    f_grav[:nr] = f_grav_rotor
    f_grav[tdb_dofs[1::2]] = -GRAVITY_M_S2 * tp.moving_mass_kg

    out_names = []
    rows = []
    for name in [d.name for d in rig.disks] + [f"amb_{s.name}" for s in rig.amb.stations]:
        b = rotor.translation_map(name)
        for d, c in enumerate("xy"):
            r = np.zeros(n)
            r[:nr] = b[d]
            rows.append(r)
            out_names.append(f"{name}_{c}")
    return SimModel(
        rig=rig,
        rotor=rotor,
        n_rotor=nr,
        n=n,
        n_axes=na,
        n_tdb=nt,
        mass=mass,
        damping0=damping0,
        gyro=gyro,
        stiffness=stiffness,
        circulatory=circ,
        ymat=ymat,
        bnl=bnl,
        tdb_dofs=tdb_dofs,
        f_grav_rotor=f_grav_rotor,
        f_grav=f_grav,
        axis_amb=axis_vectors(rig.amb),
        axis_tdb=axis_vectors(rig.amb),
        out_rows=np.array(rows),
        out_names=out_names,
        ctrl=controller_ss(rig.controller),
    )


def discrete_controller(sm: SimModel, step_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float]:
    """Trapezoidal discretisation of one axis controller and of the actuator lag.

    Returns ``Phi, Gamma, C, D`` with ``z+ = Phi z + Gamma (y + y+)`` and the
    actuator coefficients ``alpha, beta`` with ``i+ = alpha i + beta (u + u+)``.
    """
    a, b, c, d = sm.ctrl
    eye = np.eye(a.shape[0])
    left = np.linalg.inv(eye - 0.5 * step_s * a)
    phi = left @ (eye + 0.5 * step_s * a)
    gam = (left @ (0.5 * step_s * b))[:, 0]
    wa = actuator_rate_rad_s(sm.rig.amb)
    alpha = (1.0 - 0.5 * step_s * wa) / (1.0 + 0.5 * step_s * wa)
    beta = 0.5 * step_s * wa / (1.0 + 0.5 * step_s * wa)
    return phi, gam, c[0].copy(), float(d[0, 0]), alpha, beta


@lru_cache(maxsize=4)
def load_models(rig_path: str | None = None) -> tuple[Rig, RotorModel, SimModel]:
    """Rig, FE rotor and simulation model from a rig file, kept per process
    (sweep and robustness workers evaluate many points on one rig)."""
    from relev.model.rig import load_rig

    rig = load_rig(rig_path)
    rotor = build_rotor(rig)
    return rig, rotor, build_sim_model(rig, rotor)
