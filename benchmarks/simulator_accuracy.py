"""Simulator accuracy against step size: the paper's scenarios and co-existence edge points.

Run: ``python benchmarks/simulator_accuracy.py [--steps S[/F[/R]] ...] [--reference S] [--json]``.

Each case runs at the reference step (default 2.5e-6 s) and at each
candidate: ``S`` a fixed step, ``S/F`` the step ``S`` in and near contact
and the free step ``F`` elsewhere (``SimOptions.free_step_s``), ``S/F/R``
also the rub step ``R`` in a sustained contact (``SimOptions.rub_step_s``;
``-`` for either leaves it at ``S``); the energy
audit on (as ``relev simulate`` runs), samples recorded every 0.1 ms (every
0.12 ms where 0.1 ms is not a whole number of free steps). Cases:

* the scenarios fig3 to fig7 (``analysis/scenarios``), judged by their
  outcome label;
* three blow-and-settle points of the atlas grid next to the co-existence
  edge (600 N for 0.1 s on Disk 2 at 0.2 s, 0.7 s settling), judged by
  whether the rotor is left in rub and on which TDB.

For each it prints the wall time per simulated second; the peak force of
the first impact (the largest over the TDBs of the per-step peak of each
TDB's first contact episode); the whole-run peak; and, where the rotor is in
contact over the last 0.5 s, the mean contact force and mean rotor radius
there at the most loaded TDB; each as a relative difference to the
reference, and whether the outcome is the reference's. Targets: peak within
1 %, steady force and radius within 0.5 %, outcome unchanged.

Only the first impact is a converging quantity: the later impacts of a
bouncing or rubbing rotor, and with them the whole-run peak and the outcome
near a co-existence edge, change at rounding level (``relev simulate
--ensemble``), so a step change moves them as a 1e-12 perturbation does.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from relev.analysis.scenario import load_scenario
from relev.analysis.scenario_run import run_scenario
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.assembly import build_sim_model
from relev.model.simulation.inputs import Disturbance, SpeedProfile
from relev.model.simulation.result import RECOVERED_WINDOW_S, SimResult
from relev.model.simulation.rub import bring_into_rub
from relev.model.simulation.runner import SimOptions
from relev.model.unbalance import Unbalance

SCENARIOS = ("fig3", "fig4", "fig5", "fig6", "fig7")
# (speed rad/s, mass per disk kg): a no-rub point between two rub points, and
# the last rub points before no-rub along speed and along unbalance
EDGE_POINTS = ((1170.0, 20e-3), (1230.0, 22e-3), (1130.0, 18e-3))
PHASES_DEG = {"disk1": 10.0, "disk2": 0.0, "disk3": -10.0}
RECORD_S = 1e-4
TARGETS = {"first_impact": 0.01, "steady_force": 0.005, "steady_radius": 0.005}


def _steady(res: SimResult) -> tuple[str, float, float]:
    """Most loaded TDB over the last window, its mean force (N) and radius (m); ('', nan, nan) out of contact."""
    t1 = float(res.time_s[-1])
    t0 = t1 - RECOVERED_WINDOW_S
    if res.contact_free_between(t0, t1):
        return "", float("nan"), float("nan")
    name = res.most_loaded_tdb(t0, t1)
    m = res.window(t0, t1)
    return (
        name,
        float(res.channels[f"tdb_{name}_contact_force_N"][m].mean()),
        float(res.channels[f"tdb_{name}_rotor_radius_m"][m].mean()),
    )


def options(spec: str) -> SimOptions:
    """``"S"``, ``"S/F"`` or ``"S/F/R"`` as simulator options (steps in s; ``F`` or ``R`` may be ``-``)."""
    step, free, rub = [*spec.split("/"), "-", "-"][:3]
    h = float(step)
    opts = SimOptions(step_s=h, record_every=max(1, round(RECORD_S / h)), progress=False)
    return opts.with_steps(None if free == "-" else float(free), None if rub == "-" else float(rub))


def _run(case: str, spec: str, rig: Any, rotor: Any, sm: Any) -> dict[str, Any]:
    opt = options(spec)
    if case in SCENARIOS:
        run = run_scenario(load_scenario(case, rig), rig, rotor, opt)
        res, outcome = run.result, run.outcome
    else:
        speed, mass = (float(x) for x in case.split("@"))
        ub = Unbalance.on_disks(rig, {d: mass for d in PHASES_DEG}, PHASES_DEG)
        rub = bring_into_rub(sm, ub, SpeedProfile.constant(speed), Disturbance("disk2", 600.0, 0.2, 0.1, 90.0), 0.7, opt)
        res = rub.run
        outcome = f"rub at {rub.loaded_tdb}" if rub.in_rub else (rub.stopped or "no rub")
    tdb, force, radius = _steady(res)
    return {
        "wall_per_simulated_s": res.wall_time_s / res.simulated_time_s,
        "first_impact_N": max(v["first_contact_peak_force_N"] for v in res.contact_stats.values()),
        "peak_contact_force_N": res.peak_contact_force_N,
        "steady_tdb": tdb,
        "steady_force_N": force,
        "steady_radius_m": radius,
        "outcome": outcome,
        "energy_residual": res.energy.get("relative_residual") if res.energy else None,
    }


def _rel(a: float, b: float) -> float:
    return abs(a / b - 1.0) if np.isfinite(a) and np.isfinite(b) and b != 0 else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", nargs="+", default=["5e-6", "1e-5", "2e-5", "1e-5/4e-5", "5e-6/4e-5"])
    ap.add_argument("--reference", default="2.5e-6")
    ap.add_argument("--cases", nargs="+", default=[*SCENARIOS, *(f"{s:g}@{m:g}" for s, m in EDGE_POINTS)])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rig = load_rig()
    rotor = build_rotor(rig)
    sm = build_sim_model(rig, rotor)
    _run("fig5", "1e-4", rig, rotor, sm)  # JIT compile outside the timings
    rows = []
    for case in args.cases:
        ref = _run(case, args.reference, rig, rotor, sm)
        row = {"case": case, "reference": ref, "steps": {}}
        for step in args.steps:
            r = _run(case, step, rig, rotor, sm)
            r["first_impact_rel"] = _rel(r["first_impact_N"], ref["first_impact_N"])
            r["peak_rel"] = _rel(r["peak_contact_force_N"], ref["peak_contact_force_N"])
            r["steady_force_rel"] = _rel(r["steady_force_N"], ref["steady_force_N"])
            r["steady_radius_rel"] = _rel(r["steady_radius_m"], ref["steady_radius_m"])
            r["same_outcome"] = r["outcome"] == ref["outcome"]
            row["steps"][step] = r
        rows.append(row)
        if not args.json:
            print(
                f"{case:<10} reference {args.reference} s: {ref['outcome']}, first impact {ref['first_impact_N']:.0f} N, "
                f"peak {ref['peak_contact_force_N']:.0f} N, "
                f"steady {ref['steady_force_N']:.0f} N at {ref['steady_radius_m'] * 1e3:.4f} mm "
                f"({ref['wall_per_simulated_s']:.2f} s/s)"
            )
            for k, r in row["steps"].items():
                print(
                    f"{'':<10} {k:>8} s: {r['wall_per_simulated_s']:.2f} s/s  first impact {r['first_impact_rel']:.2%}  "
                    f"peak {r['peak_rel']:.2%}  steady force "
                    f"{r['steady_force_rel']:.3%}  radius {r['steady_radius_rel']:.3%}  outcome "
                    f"{'same' if r['same_outcome'] else 'CHANGED: ' + r['outcome']}"
                )
    if args.json:
        print(json.dumps({"reference_step_s": args.reference, "targets": TARGETS, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
