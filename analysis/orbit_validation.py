"""Harmonic-balance orbits against the high-fidelity simulator.

Each point runs the simulator twice. The first run goes at constant speed (or
decelerates to it from an approach speed): from the linear orbit for a
contact-free orbit, through ``relev map``'s blow for a rub orbit. Its last
revolutions are compared with the orbit there, and a run whose revolutions
repeat within ``PERIODIC_TOLERANCE`` has settled on a synchronous (periodic)
orbit. The second run starts on the orbit itself
(:func:`relev.model.orbits.start.orbit_state`) and is followed for
``ON_ORBIT_REVOLUTIONS``: the orbit's Floquet multipliers predict whether it
stays there, and a departure grows by about the largest multiplier per
revolution.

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
from relev.model.orbits.start import orbit_setup, orbit_state
from relev.model.simulation.inputs import SimSetup, SpeedProfile
from relev.model.simulation.result import SimResult
from relev.model.simulation.runner import SimOptions, simulate

PERIODIC_TOLERANCE = 0.01
"""Largest revolution-to-revolution change of the mean TDB force (or radius), relative."""
COMPARED_REVOLUTIONS = 10
APPROACH_START_S = 0.2
APPROACH_S = 1.0
"""The deceleration from the approach speed, after the blow."""
VALIDATION_OPTIONS = SimOptions(step_s=1e-5, energy_audit="off", progress=False)
ON_ORBIT_REVOLUTIONS = 100
DEPARTURE_FACTOR = 10.0
"""A run started on the orbit has left it once its distance from the orbit is this multiple of
the distance over its first revolution (the start's mismatch: the orbit's truncated harmonics)."""
START_FLOOR = 1e-6
"""A start closer to the orbit than this (fraction of the TDB clearance) is measured from this distance."""
LINEAR_DEPARTURE = 0.3
"""The departure's growth per revolution is measured below this distance (fraction of the TDB clearance)."""


def on_orbit_deviation(
    orbit: Orbit, revolutions: int = ON_ORBIT_REVOLUTIONS, options: SimOptions | None = None
) -> tuple[np.ndarray, SimResult]:
    """A run of ``revolutions`` started on ``orbit``, and over each of its revolutions the largest
    distance (fraction of the TDB clearance) between the rotor-to-ring offset at either TDB and the
    orbit's; inf for the revolutions a run that stopped early did not reach."""
    pb = orbit.problem
    sm = pb.sm
    setup = orbit_setup(orbit, revolutions)
    run = simulate(sm, setup, options or VALIDATION_OPTIONS, state=orbit_state(orbit, setup))
    ch = run.channels
    t = ch["time_s"]
    gap = pb.basis.evaluate(orbit.coef[pb.channels.gap], orbit.speed_rad_s * t)
    dist = np.zeros_like(t)
    for j, name in enumerate(sm.tdb_names):
        dx = ch[f"tdb_{name}_rotor_x_m"] - ch[f"tdb_{name}_bearing_x_m"] - gap[2 * j]
        dy = ch[f"tdb_{name}_rotor_y_m"] - ch[f"tdb_{name}_bearing_y_m"] - gap[2 * j + 1]
        dist = np.maximum(dist, np.hypot(dx, dy))
    rev = np.floor(t * orbit.speed_rad_s / (2 * np.pi)).astype(int)
    out = np.full(revolutions, np.inf)
    for k in range(revolutions):
        here = rev == k
        if here.any():
            out[k] = dist[here].max() / sm.rig.tdb.clearance_m
    return out, run


def _revolution(run: SimResult, tdb: str, t0_s: float, t1_s: float) -> tuple[float, float]:
    """The largest rotor-to-ring distance (m) and the mean contact force (N) at ``tdb`` over ``(t0_s, t1_s]``."""
    ch = run.channels
    t = ch["time_s"]
    keep = (t > t0_s) & (t <= t1_s)
    return float(ch[f"tdb_{tdb}_relative_radius_m"][keep].max()), float(ch[f"tdb_{tdb}_contact_force_N"][keep].mean())


def departure(deviation: np.ndarray) -> tuple[bool, float]:
    """Whether a run with these per-revolution distances from the orbit (:func:`on_orbit_deviation`)
    left it, and the growth of its distance per revolution while it did (nan where it stayed):
    between twice the first revolution's distance and ``LINEAR_DEPARTURE``."""
    d0 = max(float(deviation[0]), START_FLOOR)
    left = bool(np.any(deviation > DEPARTURE_FACTOR * d0))
    if not left:
        return False, float("nan")
    k1 = int(np.argmax(deviation > 2.0 * d0))
    above = np.nonzero(deviation[k1:] > LINEAR_DEPARTURE)[0]
    k2 = k1 + (int(above[0]) - 1 if len(above) else len(deviation) - 1 - k1)
    if k2 <= k1 or not np.isfinite(deviation[k2]):
        return True, float("nan")
    return True, float((deviation[k2] / deviation[k1]) ** (1.0 / (k2 - k1)))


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
    opt = options or VALIDATION_OPTIONS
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
    per_rev = [_revolution(run, names[j], t[-1] - (k + 1) * period, t[-1] - k * period) for k in range(COMPARED_REVOLUTIONS)]
    per_rev_r, per_rev_f = (list(v) for v in zip(*per_rev, strict=True))
    sim_r, sim_f = float(np.mean(per_rev_r)), float(np.mean(per_rev_f))
    spread_r = float(np.ptp(per_rev_r) / max(sim_r, 1e-12))
    spread_f = float(np.ptp(per_rev_f) / sim_f) if sim_f > 1.0 else 0.0
    stab = floquet(orbit, FLOQUET_SAMPLES) if orbit.converged else None
    fit = fit_last_revolution(problem, run, speed_rad_s)
    deviation, left, growth, first_r, first_f = np.full(1, np.nan), False, float("nan"), float("nan"), float("nan")
    if orbit.converged:
        deviation, on_run = on_orbit_deviation(orbit, options=opt)
        left, growth = departure(deviation)
        first_r, first_f = _revolution(on_run, names[j], -1.0, period)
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
        "on_orbit_radius_error": abs(float(radii[j]) - first_r) / float(radii[j]),
        "on_orbit_force_error": abs(float(forces[j]) - first_f) / float(forces[j]) if forces[j] > 1.0 else float("nan"),
        "on_orbit_start_deviation": float(deviation[0]),
        "on_orbit_largest_deviation": float(deviation.max()),
        "stays_on_orbit": orbit.converged and not left,
        "departure_growth_per_revolution": growth,
        "stability_agrees": bool(stab) and stab["stable"] == (not left),
        "fit_first_harmonic_m": float(np.hypot(*fit[problem.channels.gap][2 * j, 1:3])),
    }
