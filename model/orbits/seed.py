"""Orbits from simulations: the last revolution of a run fitted to Fourier coefficients.

A rub orbit is hard to reach from the linear orbit by harmonic balance alone:
the contact switches on with a stiffness that jumps from zero to about
1e8 N/m, so continuation stalls at grazing. A simulated steady rub gives a
start point on the rub branch instead, which Newton's method then refines.

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> from relev.model.orbits.balance import OrbitProblem
>>> rig, _, sm = load_models()
>>> problem = OrbitProblem(sm, harmonics=3)
>>> orbit = simulated_orbit(problem, 1000.0, 5e-3, revolutions=20)
>>> orbit.converged, orbit.in_contact
(True, False)
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from relev.model.contact import HertzLaw
from relev.model.orbits.balance import Orbit, OrbitProblem
from relev.model.simulation.assembly import SimModel
from relev.model.simulation.inputs import Disturbance, SimSetup, SpeedProfile
from relev.model.simulation.result import SimResult
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.simulation.state import SimState, initial_state, tdb_offsets_m

SEED_OPTIONS = SimOptions(step_s=2e-5, energy_audit="off", progress=False)
"""The simulator's settings for a seed run (those of ``relev map``)."""
START_CLEARANCE_FRACTION = 0.9
"""A seed run starts with the rotor at most this fraction of the TDB clearance from either ring."""


def clear_start(sm: SimModel, setup: SimSetup, law: HertzLaw | None = None) -> SimState:
    """The linear orbit of ``setup`` (:func:`initial_state`), or, where that orbit lies
    beyond the TDB clearance, the linear orbit of the unbalance scaled down to clear it.

    Above grazing the linear orbit lies inside the ring (0.08 mm inside on the
    Bath rig at 25 g per disk and 1047 rad/s), a penetration whose contact
    force no rig ever sees; started there, a run can throw the rotor into the
    AMB stator at once. From the cleared orbit the full unbalance drives it
    into contact within a few revolutions instead.
    """
    st = initial_state(sm, setup, law)
    radius_m = float(np.hypot(*tdb_offsets_m(sm, sm.ymat @ st.q).T).max())
    clear_m = START_CLEARANCE_FRACTION * sm.rig.tdb.clearance_m
    if radius_m <= clear_m:
        return st
    return initial_state(sm, replace(setup, unbalance=setup.unbalance.scaled(clear_m / radius_m)), law)


def fit_last_revolution(problem: OrbitProblem, run: SimResult, speed_rad_s: float) -> np.ndarray:
    """Coefficients ``(n_z, n_coef)`` fitted by least squares to the run's last revolution."""
    ch = run.channels
    t = ch["time_s"]
    keep = t >= t[-1] - 2 * np.pi / speed_rad_s
    theta = speed_rad_s * t[keep]
    sm = problem.sm
    rows = []
    for name in sm.axis_names:
        rows.append(ch[f"amb_{name}_displacement_m"][keep])
    for name in sm.axis_names:
        rows.append(ch[f"amb_{name}_command_A"][keep])
    for name in sm.axis_names:
        rows.append(ch[f"amb_{name}_current_A"][keep])
    for name in sm.tdb_names:
        for c in "xy":
            rows.append(ch[f"tdb_{name}_rotor_{c}_m"][keep] - ch[f"tdb_{name}_bearing_{c}_m"][keep])
    h = problem.basis.harmonics
    e = np.ones((len(theta), 2 * h + 1))
    for k in range(1, h + 1):
        e[:, 2 * k - 1] = np.cos(k * theta)
        e[:, 2 * k] = np.sin(k * theta)
    coef, *_ = np.linalg.lstsq(e, np.array(rows).T, rcond=None)
    return coef.T


def simulated_orbit(
    problem: OrbitProblem,
    speed_rad_s: float,
    mass_kg: float,
    disturbance: Disturbance | None = None,
    revolutions: int = 60,
    options: SimOptions = SEED_OPTIONS,
    checkpoints: tuple[int, ...] = (),
) -> Orbit:
    """Simulate ``revolutions`` at constant speed from the linear orbit cleared of the
    TDBs (:func:`clear_start`; an optional blow at its start), fit the last one, and
    refine it by Newton's method.

    With ``checkpoints`` (revolution counts below ``revolutions``) the fit is
    tried at each of them first, and the run goes on only while Newton's
    method does not converge: a settled rub is often reached long before
    the last revolution, and a quasi-periodic one gives a start that works
    at some phases of its modulation and not at others.
    """
    sm = problem.sm
    period = 2 * np.pi / speed_rad_s
    setup = SimSetup(
        duration_s=revolutions * period,
        speed=SpeedProfile.constant(speed_rad_s),
        unbalance=problem.unbalance.scaled(mass_kg),
        disturbances=[disturbance] if disturbance else [],
    )
    stops = sorted({c for c in checkpoints if 0 < c < revolutions} | {revolutions})
    state = clear_start(sm, setup, HertzLaw.for_rig(sm.rig, options.contact_form))
    done = 0
    for stop in stops:
        run = simulate(sm, replace(setup, duration_s=(stop - done) * period), options, state=state)
        if run.partial:
            # the run diverged or stopped: there is no revolution to fit
            y = problem.guess(speed_rad_s, mass_kg)
            return problem.orbit(y, speed_rad_s, mass_kg, False, 0, float("inf"))
        orbit = problem.solve(speed_rad_s, mass_kg, problem.scaled(fit_last_revolution(problem, run, speed_rad_s)))
        if orbit.converged:
            break
        state, done = run.final_state, stop
    return orbit
