"""Sweep scaling on Dask: points per minute with 1 and with 2 workers.

Run: ``python benchmarks/sweep.py [--repeats N] [--json]``.

Runs the twenty full-length points of ``analysis/sweep_specs/bench.toml`` on a
local cluster of 1 and of 2 single-threaded workers, ``--repeats`` times
each, into fresh tables. The cluster start and each worker's first model
build and JIT compile are done before the clock starts. Reports the median
points per minute, the speed-up of 2 workers over 1 (goal >= 1.8) and the
cost per point in worker-seconds.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
import time
from pathlib import Path

from relev.analysis.sweep.engine import close_client, open_client, run_sweep
from relev.analysis.sweep.point import evaluate
from relev.analysis.sweep.spec import load_spec
from relev.model.rig import load_rig

GOAL_SPEEDUP = 1.8


def _warm(client, spec) -> None:
    """Build the models and compile the kernel on every worker."""
    short = dataclasses.replace(spec.run, settle_s=0.01, strategy_s=0.01)
    n = len(client.scheduler_info()["workers"])
    futs = [client.submit(evaluate, spec.points[0], short, None, pure=False, key=f"warm-{k}") for k in range(4 * n)]
    client.gather(futs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rig = load_rig()
    spec = load_spec("bench", rig)
    out: dict[str, dict] = {}
    for workers in (1, 2):
        client = open_client(workers=workers)
        try:
            _warm(client, spec)
            times = []
            for _ in range(args.repeats):
                with tempfile.TemporaryDirectory() as d:
                    t0 = time.perf_counter()
                    run_sweep(spec, rig, Path(d) / "bench.csv", client, progress=False)
                    times.append(time.perf_counter() - t0)
        finally:
            close_client(client)
        wall = statistics.median(times)
        n = len(spec.points)
        out[str(workers)] = {
            "workers": workers,
            "points": n,
            "wall_s_runs": times,
            "wall_s_median": wall,
            "points_per_minute": 60 * n / wall,
            "worker_s_per_point": wall * workers / n,
        }
    speedup = out["2"]["points_per_minute"] / out["1"]["points_per_minute"]
    res = {"runs": out, "speedup_2_over_1": speedup, "goal": GOAL_SPEEDUP}
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"{len(spec.points)} points of {spec.path}, {args.repeats} runs each, medians")
    print("workers  points/min  wall (s)  worker-s/point")
    for r in out.values():
        print(f"{r['workers']:7d}  {r['points_per_minute']:10.1f}  {r['wall_s_median']:8.1f}  {r['worker_s_per_point']:14.2f}")
    print(f"speed-up with 2 workers: {speedup:.2f} x (goal >= {GOAL_SPEEDUP})")


if __name__ == "__main__":
    main()
