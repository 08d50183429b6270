"""Campbell diagram cost: the ``control`` path against the plain ``numpy`` eig path.

Run: ``python benchmarks/campbell.py [--speeds N] [--repeats N] [--models ...] [--json]``.

For each bearing model (``equivalent``: k_me, c_me; ``controller``: the
designed loop) the full Campbell analysis (mode tracking over ``--speeds``
speeds from 0 to 3000 rad/s and the critical-speed refinement) is timed
``--repeats`` times in this one process, alternating the two paths:

* control: :func:`relev.analysis.closed_loop.closed_loop_over_speed`, modes
  from the poles of the ``control`` system at each speed;
* numpy: the :class:`relev.model.linear_system.LinearSystem`, modes from
  ``numpy.linalg.eig``.

Each time includes building the model. Reports the median, min and max
seconds, the ratio of the medians (control over numpy), the ratio to the 2 s
goal, and the largest relative difference of the critical speeds of the
two paths.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

import numpy as np

from relev.analysis.campbell import CampbellResult, campbell
from relev.analysis.closed_loop import closed_loop_over_speed
from relev.model.linear_system import controlled_system, equivalent_bearing_system
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor

GOAL_S = 2.0
LINEAR = {"equivalent": equivalent_bearing_system, "controller": controlled_system}
PATHS = ("control", "numpy")


def _timed(path: str, model: str, rotor: Any, rig: Any, speeds: np.ndarray) -> tuple[float, CampbellResult]:
    """Wall time of one Campbell analysis by one path, model build included."""
    t0 = time.perf_counter()
    sys = closed_loop_over_speed(rotor, rig, model) if path == "control" else LINEAR[model](rotor, rig)
    res = campbell(sys, rotor.nodes_m, speeds)
    return time.perf_counter() - t0, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--models", nargs="+", choices=list(LINEAR), default=list(LINEAR))
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rig = load_rig()
    rotor = build_rotor(rig)
    speeds = np.linspace(0.0, 3000.0, args.speeds)
    rows: list[dict[str, Any]] = []
    for model in args.models:
        walls: dict[str, list[float]] = {p: [] for p in PATHS}
        last: dict[str, CampbellResult] = {}
        for _ in range(args.repeats):
            for p in PATHS:
                wall, last[p] = _timed(p, model, rotor, rig, speeds)
                walls[p].append(wall)
        med = {p: statistics.median(w) for p, w in walls.items()}
        crit = [(a.speed_rad_s, b.speed_rad_s) for a, b in zip(last["control"].critical_speeds, last["numpy"].critical_speeds)]
        same = len(last["control"].critical_speeds) == len(last["numpy"].critical_speeds)
        rows.append(
            {
                "model": model,
                "n_states": closed_loop_over_speed(rotor, rig, model).n_states,
                "median_s": med,
                "min_s": {p: min(w) for p, w in walls.items()},
                "max_s": {p: max(w) for p, w in walls.items()},
                "ratio_control_to_numpy": med["control"] / med["numpy"],
                "ratio_to_goal": {p: m / GOAL_S for p, m in med.items()},
                "critical_speeds_same_count": same,
                "critical_speed_max_rel_diff": max(abs(a / b - 1.0) for a, b in crit) if crit else float("nan"),
            }
        )
    out = {
        "speeds": args.speeds,
        "repeats": args.repeats,
        "goal_s": GOAL_S,
        "rotor_dof": rotor.n_dof,
        "rows": rows,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"Campbell over {args.speeds} speeds, full rotor ({rotor.n_dof} DOF), {args.repeats} repeats, goal {GOAL_S:g} s")
    print("model        states  path     median s  [min, max]        x goal   control/numpy  crit. speed diff")
    for r in rows:
        for p in PATHS:
            ratio = f"{r['ratio_control_to_numpy']:13.3f}" if p == "control" else " " * 13
            diff = f"{r['critical_speed_max_rel_diff']:.1e}" if p == "control" else ""
            print(
                f"{r['model']:<12} {r['n_states']:>6}  {p:<7} {r['median_s'][p]:9.2f}  "
                f"[{r['min_s'][p]:.2f}, {r['max_s'][p]:.2f}]  {r['ratio_to_goal'][p]:7.1f}  {ratio}  {diff}"
            )


if __name__ == "__main__":
    main()
