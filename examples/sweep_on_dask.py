"""A sweep on Dask: speed x unbalance x strategy in the high-fidelity simulator, and its atlas.

Shows relev.analysis.sweep: a SPEC file (analysis/sweep_specs/*.toml) lists the
grid; each point brings the rotor into rub from its contact-free orbit and runs
every strategy from there, as one Dask task. Each finished point is stored in
the CSV table at once, so a sweep run again resumes: the second call below
computes nothing. The atlas, one panel per strategy, is drawn from the table
alone.

Run from the repository root (``--quick``: the 16 short points of the ``tiny``
SPEC; the default ``bench`` SPEC has 20 full-length points)::

    python examples/sweep_on_dask.py [--spec NAME_OR_FILE] [--workers N] [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from relev.analysis.sweep.atlas import load_atlas
from relev.analysis.sweep.engine import close_client, open_client, prepare_sweep, run_sweep
from relev.analysis.sweep.spec import load_spec
from relev.model.output import write_json
from relev.model.rig import load_rig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default="bench", help="a shipped SPEC name or a SPEC file")
    parser.add_argument("--workers", type=int, default=None, help="local Dask worker processes (default: one per core)")
    parser.add_argument("--scheduler", default=None, help="address of a running Dask scheduler instead of a local cluster")
    parser.add_argument("--quick", action="store_true", help="the tiny SPEC")
    parser.add_argument(
        "--out", type=Path, default=Path("out/examples/sweep_on_dask"), help="output folder (default: %(default)s)"
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    rig = load_rig()
    spec = load_spec("tiny" if args.quick else args.spec, rig)
    table = args.out / f"{spec.name}.csv"
    # checks a table already there against the SPEC and the rig before any worker starts
    start = prepare_sweep(spec, rig, table)

    client = open_client(args.scheduler, args.workers)
    try:
        first = run_sweep(spec, rig, start, client, progress=True)
        again = run_sweep(spec, rig, table, client, progress=False)  # resumes: every point is stored
    finally:
        close_client(client)

    atlas = load_atlas(table)
    figures = atlas.plot(args.out / spec.name)
    summary = {
        "spec": spec.name,
        "first_run": first.summary(),
        "second_run_computed": again.summary()["n_computed"],
        "atlas": atlas.summary(),
        "figures": [str(p) for p in figures],
    }
    write_json(args.out / "summary.json", summary)

    print(
        f"sweep {spec.name}: {first.n_points} points, {len(first.computed)} computed "
        f"in {first.wall_time_s:.1f} s, {first.failed} failed"
    )
    print(f"run again: {len(again.computed)} computed (resumed from {table})")
    for strategy, counts in atlas.counts().items():
        print(f"  {strategy}: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    print(f"wrote {table.name}, {', '.join(p.name for p in figures)} and summary.json in {args.out}")


# the guard matters here: each Dask worker process starts by importing this file
if __name__ == "__main__":
    main()
