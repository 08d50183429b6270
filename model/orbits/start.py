"""The simulator's complete state on a harmonic-balance orbit, to start a run on it.

An orbit keeps only its output channels (AMB displacements, commands and
currents, the rotor-to-ring offsets at the TDBs). The rest of the state
follows from the nonlinear inputs' harmonics through the linear part
(:class:`relev.model.orbits.linear.HarmonicSystem`): every rotor and ring
coordinate from ``mech_*``, the controller states from the displacements
and the mean commands. The contact forces are the orbit's own, friction
included, so the run's first step starts from the orbit's forces.

Whether a run started there stays on the orbit is what its Floquet
multipliers predict (:mod:`relev.model.orbits.floquet`).

Examples
--------
>>> import numpy as np
>>> from relev.model.simulation.assembly import load_models
>>> from relev.model.orbits.balance import OrbitProblem
>>> rig, _, sm = load_models()
>>> orbit = OrbitProblem(sm, harmonics=3).solve(1000.0, 5e-3)
>>> st = orbit_state(orbit)
>>> y = sm.ymat @ st.q
>>> bool(np.allclose(y[: sm.n_axes], orbit.coef[: sm.n_axes] @ [1, 1, 0, 1, 0, 1, 0], atol=1e-9))
True
"""

from __future__ import annotations

import numpy as np

from relev.model.orbits.balance import Orbit
from relev.model.simulation.inputs import SimSetup, SpeedProfile
from relev.model.simulation.state import SimState, state_at


def orbit_setup(orbit: Orbit, revolutions: float) -> SimSetup:
    """A run of ``revolutions`` at the orbit's constant speed and unbalance, from angle 0 at time 0."""
    pb = orbit.problem
    return SimSetup(
        revolutions * 2 * np.pi / orbit.speed_rad_s,
        SpeedProfile.constant(orbit.speed_rad_s),
        pb.unbalance.scaled(orbit.mass_kg),
        gravity=pb.gravity,
    )


def orbit_state(orbit: Orbit, setup: SimSetup | None = None) -> SimState:
    """The state on ``orbit`` at ``setup``'s start (default :func:`orbit_setup`), whose speed profile
    must hold the orbit's speed there; the orbit's angle is the profile's rotor angle."""
    pb = orbit.problem
    sm, ch, basis = pb.sm, pb.channels, pb.basis
    setup = setup or orbit_setup(orbit, 1.0)
    speed, theta = setup.start_speed_and_angle()
    if not np.isclose(speed, orbit.speed_rad_s, rtol=1e-12):
        raise ValueError(f"the run starts at {speed:g} rad/s, the orbit is at {orbit.speed_rad_s:g} rad/s")
    hs = pb.harmonic_system(orbit.speed_rad_s)
    # the nonlinear inputs over the revolution, then their harmonics
    z = orbit.coef @ basis.synthesis.T
    zdot = orbit.speed_rad_s * (orbit.coef @ basis.angular.T) @ basis.synthesis.T
    w, _, _ = pb.laws(orbit.speed_rad_s).evaluate(z, zdot)
    z_at = basis.evaluate(orbit.coef, theta)
    zdot_at = orbit.speed_rad_s * basis.evaluate(orbit.coef @ basis.angular.T, theta)
    wk = basis.to_complex(w @ basis.analysis.T)
    mech = np.einsum("knw,wk->kn", hs.mech_gain, wk) + orbit.mass_kg * hs.mech_unbalance + hs.mech_gravity
    xk = basis.to_complex(orbit.coef[ch.x]).T
    ctrl = hs.controller_states(xk, orbit.coef[ch.u, 0])
    k = np.arange(basis.harmonics + 1)
    turn = np.exp(1j * k * theta)
    q = np.real(turn @ mech)
    v = np.real((1j * k * orbit.speed_rad_s * turn) @ mech)
    ctrl_z = np.real(np.einsum("k,kac->ac", turn, ctrl))
    cur = basis.evaluate(orbit.coef[ch.i], theta)
    at = pb.laws(orbit.speed_rad_s).evaluate(z_at[:, None], zdot_at[:, None])[0][:, 0]
    contact = at[2 * sm.n_axes :].reshape(sm.n_tdb, 2)
    return state_at(sm, setup, q, v, ctrl_z, cur, contact_n=contact)
