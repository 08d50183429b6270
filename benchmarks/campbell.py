"""Campbell diagram cost and accuracy: modal tracking against whole-system tracking.

Run: ``python benchmarks/campbell.py [--speeds N] [--repeats N] [--full-repeats N] [--models ...] [--json]``.

For each bearing model (``equivalent``: k_me, c_me; ``controller``: the
designed loop) the whole Campbell analysis (mode tracking over ``--speeds``
speeds from 0 to 3000 rad/s and the critical-speed refinement) is timed in
this one process, the paths alternating:

* control: :func:`relev.analysis.closed_loop.closed_loop_over_speed`, modes
  from the poles of the ``control`` system, tracked on its truncation to the
  rotor modes below ``TRACKING_CUTOFF_RAD_S`` (what ``relev campbell`` runs);
* numpy: the same on the :class:`relev.model.linear_system.LinearSystem`,
  modes from ``numpy.linalg.eig``;
* whole: the ``control`` loop tracked on all its states (``--full-repeats``
  times; it is the reference of the accuracy columns).

Each time includes building the model. Reports the median, min and max
seconds, the ratio to the 2 s goal and to the whole-system path, and the
largest differences to the whole-system path: relative in frequency, in log
decrement (relative to max(|log dec|, 0.01)) and in critical speed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

import numpy as np

from relev.analysis.campbell import TRACKING_CUTOFF_RAD_S, CampbellResult, campbell
from relev.analysis.closed_loop import closed_loop_over_speed
from relev.model.linear_system import controlled_system, equivalent_bearing_system
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor

GOAL_S = 2.0
LINEAR = {"equivalent": equivalent_bearing_system, "controller": controlled_system}
PATHS = ("control", "numpy", "whole")


def _timed(path: str, model: str, rotor: Any, rig: Any, speeds: np.ndarray) -> tuple[float, CampbellResult]:
    """Wall time of one Campbell analysis by one path, model build included."""
    t0 = time.perf_counter()
    sys = LINEAR[model](rotor, rig) if path == "numpy" else closed_loop_over_speed(rotor, rig, model)
    cutoff = None if path == "whole" else TRACKING_CUTOFF_RAD_S
    res = campbell(sys, rotor.nodes_m, speeds, tracking_cutoff_rad_s=cutoff)
    return time.perf_counter() - t0, res


def _differences(res: CampbellResult, ref: CampbellResult) -> dict[str, float]:
    """Largest differences of ``res`` to ``ref`` (inf if the tracked modes differ)."""
    if res.frequencies_rad_s.shape != ref.frequencies_rad_s.shape or res.whirl != ref.whirl or res.kind != ref.kind:
        return {"frequency": np.inf, "log_dec": np.inf, "critical_speed": np.inf}
    crit = [(a.speed_rad_s, b.speed_rad_s) for a, b in zip(res.critical_speeds, ref.critical_speeds)]
    same = len(res.critical_speeds) == len(ref.critical_speeds)
    ld_scale = np.maximum(np.abs(ref.log_dec), 1e-2)
    return {
        "frequency": float(np.nanmax(np.abs(res.frequencies_rad_s / ref.frequencies_rad_s - 1.0))),
        "log_dec": float(np.nanmax(np.abs(res.log_dec - ref.log_dec) / ld_scale)),
        "critical_speed": max(abs(a / b - 1.0) for a, b in crit) if same and crit else np.inf,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--full-repeats", type=int, default=1)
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
        for k in range(max(args.repeats, args.full_repeats)):
            for p in PATHS:
                if k < (args.full_repeats if p == "whole" else args.repeats):
                    wall, last[p] = _timed(p, model, rotor, rig, speeds)
                    walls[p].append(wall)
        med = {p: statistics.median(w) for p, w in walls.items()}
        loop = closed_loop_over_speed(rotor, rig, model)
        rows.append(
            {
                "model": model,
                "n_states": loop.n_states,
                "n_states_tracked": loop.truncated(TRACKING_CUTOFF_RAD_S).n_states,
                "median_s": med,
                "min_s": {p: min(w) for p, w in walls.items()},
                "max_s": {p: max(w) for p, w in walls.items()},
                "ratio_to_goal": {p: m / GOAL_S for p, m in med.items()},
                "ratio_to_whole": {p: m / med["whole"] for p, m in med.items()},
                "difference_to_whole": {p: _differences(last[p], last["whole"]) for p in PATHS},
            }
        )
    out = {
        "speeds": args.speeds,
        "repeats": args.repeats,
        "full_repeats": args.full_repeats,
        "goal_s": GOAL_S,
        "tracking_cutoff_rad_s": TRACKING_CUTOFF_RAD_S,
        "rotor_dof": rotor.n_dof,
        "rows": rows,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(
        f"Campbell over {args.speeds} speeds, full rotor ({rotor.n_dof} DOF), tracking on rotor modes below "
        f"{TRACKING_CUTOFF_RAD_S:g} rad/s, {args.repeats} repeats ({args.full_repeats} whole), goal {GOAL_S:g} s"
    )
    print("model        states  path     median s  [min, max]       x goal  x whole   d freq   d logdec  d crit")
    for r in rows:
        for p in PATHS:
            d = r["difference_to_whole"][p]
            states = r["n_states"] if p == "whole" else r["n_states_tracked"]
            print(
                f"{r['model']:<12} {states:>6}  {p:<7} {r['median_s'][p]:9.2f}  [{r['min_s'][p]:.2f}, {r['max_s'][p]:.2f}]"
                f"  {r['ratio_to_goal'][p]:6.2f}  {r['ratio_to_whole'][p]:7.3f}  {d['frequency']:.1e}  {d['log_dec']:.1e}"
                f"   {d['critical_speed']:.1e}"
            )


if __name__ == "__main__":
    main()
