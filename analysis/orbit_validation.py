"""Harmonic-balance orbits against the high-fidelity simulator.

Each point runs the simulator at constant speed (or decelerating to it from an
approach speed): from the linear orbit for a contact-free orbit, through
``relev map``'s blow for a rub orbit, and compares its last revolutions with
the orbit there. A run whose
revolutions repeat within ``PERIODIC_TOLERANCE`` has settled on a synchronous
(periodic) orbit; the Floquet multipliers predict whether it should.

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> from relev.model.orbits.balance import Orbit, OrbitProblem
>>> rig, _, sm = load_models()
>>> row = validate_point(OrbitProblem(sm, 3), 1000.0, 5e-3, "free", revolutions=40)
>>> row["radius_error"] < 0.03, row["simulation_periodic"]
(True, True)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from relev.analysis.orbit_map import FLOQUET_SAMPLES, SEED_BLOW, SEED_CHECKPOINTS, SEED_REVOLUTIONS
from relev.model.orbits.balance import Orbit, OrbitProblem
from relev.model.orbits.floquet import floquet
from relev.model.orbits.seed import SEED_OPTIONS, fit_last_revolution, simulated_orbit
from relev.model.simulation.inputs import SimSetup, SpeedProfile
from relev.model.simulation.runner import SimOptions, simulate

PERIODIC_TOLERANCE = 0.01
"""Largest revolution-to-revolution change of the mean TDB force (or radius), relative."""
COMPARED_REVOLUTIONS = 10
APPROACH_START_S = 0.2
APPROACH_S = 1.0
"""The deceleration from the approach speed, after the blow."""


def validate_point(
    problem: OrbitProblem,
    speed_rad_s: float,
    mass_kg: float,
    branch: str,
    revolutions: int = SEED_REVOLUTIONS,
    options: SimOptions | None = None,
    orbit: Orbit | None = None,
    approach_rad_s: float | None = None,
) -> dict[str, Any]:
    """One row of the validation table: radius and force of the orbit and of the simulation.

    ``branch`` is ``"free"`` or ``"rub"``. Radii are the largest rotor-to-ring
    distance at the more loaded TDB (m); forces its mean contact force (N).
    The orbit is ``orbit`` if given, else solved (free) or refined from a
    simulated rub (rub). With ``approach_rad_s`` the run starts there (with
    the blow) and decelerates to ``speed_rad_s`` over ``APPROACH_S``: where the
    linear orbit at ``speed_rad_s`` would pass the AMB clearance, the rub is
    reached from a speed where it is not.
    """
    opt = options or SimOptions(step_s=1e-5, energy_audit="off", progress=False)
    if branch not in ("free", "rub"):
        raise ValueError(f"branch must be 'free' or 'rub', not {branch!r}")
    if orbit is None and branch == "rub":
        # a torus-unstable rub is fitted from the quasi-periodic run at several revolution counts
        orbit = simulated_orbit(problem, speed_rad_s, mass_kg, SEED_BLOW, SEED_REVOLUTIONS, SEED_OPTIONS, SEED_CHECKPOINTS)
    elif orbit is None:
        orbit = problem.solve(speed_rad_s, mass_kg)
    disturbances = [SEED_BLOW] if branch == "rub" else []
    period = 2 * np.pi / speed_rad_s
    if approach_rad_s is None:
        speed, lead_s = SpeedProfile.constant(speed_rad_s), 0.0
    else:
        lead_s = APPROACH_START_S + APPROACH_S
        speed = SpeedProfile.ramp(APPROACH_START_S, lead_s, approach_rad_s, speed_rad_s)
    setup = SimSetup(lead_s + revolutions * period, speed, problem.unbalance.scaled(mass_kg), disturbances=disturbances)
    run = simulate(problem.sm, setup, opt)
    ch = run.channels
    t = ch["time_s"]
    names = problem.sm.tdb_names
    radii = orbit.tdb_radius_m()
    forces = orbit.contact_force_N().mean(axis=1)
    j = int(np.argmax(forces)) if forces.max() > 0 else int(np.argmax(radii))
    per_rev_r, per_rev_f = [], []
    for k in range(COMPARED_REVOLUTIONS):
        keep = (t > t[-1] - (k + 1) * period) & (t <= t[-1] - k * period)
        per_rev_r.append(ch[f"tdb_{names[j]}_relative_radius_m"][keep].max())
        per_rev_f.append(ch[f"tdb_{names[j]}_contact_force_N"][keep].mean())
    sim_r, sim_f = float(np.mean(per_rev_r)), float(np.mean(per_rev_f))
    spread_r = float(np.ptp(per_rev_r) / max(sim_r, 1e-12))
    spread_f = float(np.ptp(per_rev_f) / sim_f) if sim_f > 1.0 else 0.0
    stab = floquet(orbit, FLOQUET_SAMPLES) if orbit.converged else None
    fit = fit_last_revolution(problem, run, speed_rad_s)
    return {
        "speed_rad_s": speed_rad_s,
        "mass_kg": mass_kg,
        "branch": branch,
        "approach_from_rad_s": approach_rad_s,
        "tdb": names[j],
        "converged": orbit.converged,
        "orbit_radius_m": float(radii[j]),
        "simulation_radius_m": sim_r,
        "radius_error": abs(float(radii[j]) - sim_r) / sim_r,
        "orbit_mean_force_N": float(forces[j]),
        "simulation_mean_force_N": sim_f,
        "force_error": abs(float(forces[j]) - sim_f) / sim_f if sim_f > 1.0 else float("nan"),
        "simulation_periodic": max(spread_r, spread_f) < PERIODIC_TOLERANCE,
        "simulation_spread": max(spread_r, spread_f),
        "predicted_stable": bool(stab and stab["stable"]),
        "max_multiplier": stab["max_multiplier"] if stab else float("nan"),
        "critical_kind": stab["kind"] if stab else "",
        "stability_agrees": bool(stab) and (stab["stable"] == (max(spread_r, spread_f) < PERIODIC_TOLERANCE)),
        "fit_first_harmonic_m": float(np.hypot(*fit[problem.channels.gap][2 * j, 1:3])),
    }
