"""The complete state of a simulation, and the steady orbit a run starts on.

Examples
--------
The steady orbit under 1 g on Disk 2 at 900 rad/s is clear of the TDBs:

>>> from relev.model.simulation.assembly import load_models
>>> rig, _, sm = load_models()
>>> from relev.model.simulation.inputs import SimSetup, SpeedProfile
>>> from relev.model.unbalance import Unbalance
>>> setup = SimSetup(0.002, SpeedProfile.constant(900.0), Unbalance.on_disks(rig, {"disk2": 1e-3}))
>>> st = initial_state(sm, setup)
>>> st.q.shape == (sm.n,), bool(st.lam.max() == 0.0)
(True, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from relev.model.amb import axis_force
from relev.model.contact import HertzLaw
from relev.model.linear_system import controlled_system
from relev.model.simulation.assembly import SimModel
from relev.model.simulation.inputs import SimSetup
from relev.model.simulation.step_tables import exo_distribution, exo_tables


@dataclass
class SimState:
    """Complete state of the simulated system at one instant."""

    t_s: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    ctrl_z: np.ndarray
    cur: np.ndarray
    usat: np.ndarray
    piston: np.ndarray
    demand: np.ndarray
    f_nl: np.ndarray
    lam: np.ndarray

    def copy(self) -> SimState:
        return SimState(
            self.t_s,
            *(np.array(getattr(self, f)) for f in ("q", "v", "a", "ctrl_z", "cur", "usat", "piston", "demand", "f_nl", "lam")),
        )


def initial_state(sm: SimModel, setup: SimSetup, law: HertzLaw | None = None) -> SimState:
    """Steady contact-free orbit of the linearised loop at the start speed.

    The synchronous response to the unbalance and the static deflection under
    gravity are solved on the assembled linear closed loop (same controller
    states as the kernel); the nonlinear forces are then evaluated at that
    state and the accelerations made consistent with them, so the run starts
    on (close to) its orbit with no artificial transient.
    """
    rig = sm.rig
    speed0, theta0 = setup.start_speed_and_angle()
    cl = controlled_system(sm.rotor, rig)
    a = cl.A(speed0)
    x = np.zeros(cl.n_states)
    if speed0 > 0:
        f = setup.unbalance.phasor(sm.rotor, speed0)
        xc = np.linalg.solve(1j * speed0 * np.eye(cl.n_states) - a, cl.B_force @ f)
        x += np.real(xc * np.exp(1j * theta0))
    if setup.gravity:
        x += np.linalg.solve(a, -cl.B_force @ sm.f_grav_rotor)
    nr, na = sm.n_rotor, sm.n_axes
    nc = sm.ctrl[0].shape[0]
    q = np.zeros(sm.n)
    v = np.zeros(sm.n)
    q[:nr] = x[:nr]
    v[:nr] = x[nr : 2 * nr]
    if setup.gravity:
        q[sm.tdb_dofs[1::2]] = sm.f_grav[sm.tdb_dofs[1::2]] / rig.tdb.support_stiffness_n_m
    cur = x[2 * nr : 2 * nr + na].copy()
    ctrl_z = x[2 * nr + na :].reshape(na, nc).copy()
    return state_at(sm, setup, q, v, ctrl_z, cur, law=law)


def state_at(
    sm: SimModel,
    setup: SimSetup,
    q: np.ndarray,
    v: np.ndarray,
    ctrl_z: np.ndarray,
    cur: np.ndarray,
    contact_n: np.ndarray | None = None,
    law: HertzLaw | None = None,
) -> SimState:
    """The state at ``setup``'s start with displacements ``q`` and velocities ``v`` (m, m/s, every
    degree of freedom), controller states ``ctrl_z`` ``(n_axes, n_c)`` and coil currents ``cur`` (A):
    the saturated commands, the AMB and contact forces there and accelerations consistent with them.

    ``contact_n`` ``(n_tdb, 2)`` gives each TDB's contact force on the rotor (N, x and y, friction
    included); by default it is the Hertz law's normal force at the penetration.
    """
    rig = sm.rig
    na, nt = sm.n_axes, sm.n_tdb
    speed0, theta0 = setup.start_speed_and_angle()
    y = sm.ymat @ q
    cc, dc = sm.ctrl[2][0], sm.ctrl[3][0, 0]
    i0 = rig.amb.bias_current_a
    usat = np.clip(ctrl_z @ cc + dc * y[:na], -i0, i0)
    f_nl = np.zeros(na + 2 * nt)
    f_nl[:na] = axis_force(rig.amb, y[:na], cur)
    lam = np.zeros(nt)
    law = law or HertzLaw.for_rig(rig)
    for j, d in enumerate(tdb_offsets_m(sm, y)):
        r = float(np.hypot(*d))
        if contact_n is not None:
            f_nl[na + 2 * j : na + 2 * j + 2] = contact_n[j]
            lam[j] = max(-float(contact_n[j] @ d) / r, 0.0) if r > 0.0 else 0.0
        elif r > rig.tdb.clearance_m:
            lam[j] = law.force(r - rig.tdb.clearance_m)
            f_nl[na + 2 * j : na + 2 * j + 2] = -lam[j] * d / r
    state = SimState(setup.start_s, q, v, np.zeros(sm.n), ctrl_z, cur, usat, np.zeros(2 * nt), np.zeros(2 * nt), f_nl, lam)
    state.a = consistent_acceleration(sm, setup, state, speed0, theta0)
    return state


def tdb_offsets_m(sm: SimModel, y: np.ndarray) -> np.ndarray:
    """The rotor's displacement (m) relative to each TDB's ring, ``(n_tdb, 2)`` in x and y,
    from the outputs ``y = sm.ymat @ q``."""
    na, nt = sm.n_axes, sm.n_tdb
    return (y[na : na + 2 * nt] - y[na + 2 * nt : na + 4 * nt]).reshape(nt, 2)


def consistent_acceleration(sm: SimModel, setup: SimSetup, st: SimState, speed: float, theta: float) -> np.ndarray:
    exo = exo_tables(setup, np.array([st.t_s]), np.array([theta]), np.array([speed]))
    f = sm.f_grav * (1.0 if setup.gravity else 0.0) + exo_distribution(sm, setup) @ exo[0] + sm.bnl @ st.f_nl
    kte, cte = sm.rig.tdb.support_stiffness_n_m, sm.rig.tdb.support_damping_n_s_m
    wp = 2 * np.pi * sm.rig.tdb.actuator_bandwidth_hz
    f[sm.tdb_dofs] += kte * st.piston + cte * wp * (st.demand - st.piston)
    rhs = f - sm.damping(speed) @ st.v - sm.stiffness_at(speed) @ st.q
    return np.linalg.solve(sm.mass, rhs)
