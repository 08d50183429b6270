"""Co-existence map by periodic orbits against ``relev map``, on the same grid.

Run: ``python benchmarks/orbits.py [--repeats N]``. Times ``relev map``
(blow and settle at each point, two workers) and
:func:`relev.analysis.orbit_map.orbit_map` (harmonic balance, using the
second core where the answer cannot change, :mod:`relev.model.orbits.forked`:
with the rub orbits on the grid and their Floquet multipliers, without the
multipliers, and the folds and grazing alone, which is all the co-existence
region needs) alternately in one process, and prints the medians and their
ratio to ``relev map``'s time; the target ratio is 1/20.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from relev.analysis.coexistence import coexistence_map
from relev.analysis.orbit_map import orbit_map
from relev.defaults import MAP_DURATION_S, MAP_FORCE_N, MAP_MASSES_G, MAP_SPEEDS_RAD_S
from relev.model.simulation.assembly import load_models
from relev.model.simulation.inputs import Disturbance


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    a, b, step = MAP_SPEEDS_RAD_S
    speeds = np.arange(a, b + 0.5 * step, step)
    masses = np.array(MAP_MASSES_G) * 1e-3
    _, _, sm = load_models()
    variants = {
        "orbit map, with Floquet": {"stability": True},
        "orbit map, no Floquet": {"stability": False},
        "folds and grazing only": {"stability": False, "grid_orbits": False},
    }
    times: dict[str, list[float]] = {"relev map (2 workers)": [], **{k: [] for k in variants}}
    for _ in range(args.repeats):
        t = time.perf_counter()
        coexistence_map(speeds, masses, Disturbance("disk2", MAP_FORCE_N, 0.5, MAP_DURATION_S, 90.0), progress=False)
        times["relev map (2 workers)"].append(time.perf_counter() - t)
        for label, kw in variants.items():
            t = time.perf_counter()
            orbit_map(sm, speeds, masses, progress=False, **kw)
            times[label].append(time.perf_counter() - t)
    base = statistics.median(times["relev map (2 workers)"])
    print(f"grid: {len(speeds)} speeds x {len(masses)} masses, {args.repeats} repeats alternated")
    for label, v in times.items():
        med = statistics.median(v)
        print(f"{label:28s} {med:7.2f} s  [{min(v):.2f}, {max(v):.2f}]  ratio to relev map {med / base:.3f}")


if __name__ == "__main__":
    main()
