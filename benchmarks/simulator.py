"""Simulator performance: wall time per simulated second of the fig7 scenario.

Run: ``python benchmarks/simulator.py [--repeats N] [--json]``.

Reports, for the full FE model at the step of the convergence study (1e-5 s)
and at twice that step, the median wall time per simulated second over
``--repeats`` runs in one process (the JIT compile is done first and timed
apart), the number of steps, the cost per step, and the ratio to the 0.5 s/s
target and to the 0.34 s/s of a compiled Newmark prototype of the same
model. The energy audit is timed both on and off.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from relev.analysis.scenario import load_scenario
from relev.analysis.scenario_run import run_scenario
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.runner import SimOptions

TARGET_S_PER_S = 0.5
PROTOTYPE_S_PER_S = 0.34


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenario", default="fig7")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rig = load_rig()
    rotor = build_rotor(rig)
    sc = load_scenario(args.scenario, rig)
    t0 = time.perf_counter()
    run_scenario(sc, rig, rotor, SimOptions(progress=False))
    first = time.perf_counter() - t0
    rows = []
    for step in (1e-5, 2e-5):
        for audit in (False, True):
            walls, steps = [], 0
            for _ in range(args.repeats):
                r = run_scenario(sc, rig, rotor, SimOptions(step_s=step, energy_audit=audit, progress=False)).result
                walls.append(r.wall_time_s / r.simulated_time_s)
                steps = r.steps
                sim_t = r.simulated_time_s
                status = r.status
            med = statistics.median(walls)
            rows.append(
                {
                    "step_s": step,
                    "energy_audit": audit,
                    "median_wall_per_simulated_s": med,
                    "min": min(walls),
                    "max": max(walls),
                    "steps_per_simulated_s": steps / sim_t,
                    "cost_per_step_us": med / (steps / sim_t) * 1e6,
                    "ratio_to_target": med / TARGET_S_PER_S,
                    "ratio_to_prototype": med / PROTOTYPE_S_PER_S,
                    "run_status": status,
                    "simulated_s": sim_t,
                }
            )
    out = {
        "scenario": sc.name,
        "model": f"full FE, {rotor.n_dof} rotor coordinates + 4 TDB",
        "first_run_including_jit_s": first,
        "repeats": args.repeats,
        "rows": rows,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{sc.name} on the full model ({rotor.n_dof} rotor DOF); first run incl. JIT {first:.1f} s")
    print(f"run status: {rows[0]['run_status']} ({rows[0]['simulated_s']:.3f} s simulated)")
    print("step (s)  audit  median s/s  [min, max]     steps/s   us/step  x target  x prototype")
    for r in rows:
        print(
            f"{r['step_s']:.0e}   {'on ' if r['energy_audit'] else 'off'}    {r['median_wall_per_simulated_s']:.3f}"
            f"   [{r['min']:.3f}, {r['max']:.3f}]   {r['steps_per_simulated_s']:.0f}   {r['cost_per_step_us']:.2f}"
            f"     {r['ratio_to_target']:.2f}      {r['ratio_to_prototype']:.2f}"
        )


if __name__ == "__main__":
    main()
