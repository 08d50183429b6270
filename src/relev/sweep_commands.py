"""Subcommands of the distributed studies: sweep, atlas, robustness."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from relev.analysis.sweep.atlas import Atlas
from relev.analysis.sweep.engine import SchedulerUnreachable, TableMismatch, close_client, dask_map, open_client, run_sweep
from relev.analysis.sweep.spec import load_spec
from relev.analysis.sweep.table import read_table
from relev.cli import BadInput, CommandFailed, emit, out_dir
from relev.model.output import write_json
from relev.model.progress import log
from relev.model.rig import load_rig
from relev.ocp.case import case_path, load_case
from relev.ocp.robustness import Job, robustness
from relev.sim_commands import scenario_marks


def _client(args: argparse.Namespace) -> Any:
    try:
        return open_client(args.scheduler, args.workers)
    except SchedulerUnreachable as exc:
        raise BadInput(str(exc)) from None


def _marks(rig_path: str | None) -> list[tuple[float, float, str]]:
    from relev.ocp.case import CASE_DIR

    rig = load_rig(rig_path)
    marks = scenario_marks(rig_path)
    for p in sorted(CASE_DIR.glob("*.toml")):
        c = load_case(p, rig)
        marks.append((c.speed_rad_s, c.unbalance.mass_per_disk_kg, f"case {c.name}"))
    return marks


def cmd_sweep(args: argparse.Namespace) -> dict[str, Any]:
    rig = load_rig(args.rig)
    spec = load_spec(args.spec, rig)
    out = out_dir(args)
    table = out / f"{spec.name}.csv"
    client = _client(args)
    try:
        log(f"sweep {spec.name}: {len(spec.points)} points x {len(spec.run.strategies)} strategies on {client}")
        rep = run_sweep(spec, rig, table, client, progress=True)
    except TableMismatch as exc:
        raise BadInput(str(exc)) from None
    finally:
        close_client(client)
    s = {**rep.summary(), "spec": spec.path}
    atlas = Atlas(read_table(table))
    s["atlas"] = atlas.summary()
    s["figures"] = [str(p) for p in atlas.plot(out / f"{spec.name}_atlas", args.pdf, _marks(args.rig))]
    write_json(out / f"{spec.name}_summary.json", s)
    emit(args, s, lambda: f"{rep.n_points} points, {len(rep.computed)} computed now, {rep.failed} failed -> {table}")
    return s


def cmd_atlas(args: argparse.Namespace) -> dict[str, Any]:
    p = Path(args.table)
    if not p.exists():
        raise BadInput(f"{p}: no such table")
    try:
        rows = read_table(p)
    except (KeyError, ValueError) as exc:
        raise BadInput(f"{p}: not a sweep table ({exc})") from None
    if not rows or "strategy" not in rows[0]:
        raise BadInput(f"{p}: not a sweep table (no rows or no 'strategy' column)")
    out = out_dir(args)
    atlas = Atlas(rows)
    s = atlas.summary()
    s["figures"] = [str(f) for f in atlas.plot(out / f"{p.stem}_atlas", args.pdf, _marks(args.rig))]
    emit(args, s, lambda: "\n".join(f"{k}: {v}" for k, v in s["outcome_counts"].items()))
    return s


def cmd_robustness(args: argparse.Namespace) -> dict[str, Any]:
    if args.replan_samples < 0 or args.samples < 1:
        raise BadInput("--samples must be at least 1 and --replan-samples at least 0")
    rig = load_rig(args.rig)
    case = load_case(args.case, rig)
    out = out_dir(args)
    traj = Path(args.trajectory) if args.trajectory else Path(args.recovery_dir) / f"{case.name}_both" / "optimal_inputs.npz"
    if not traj.exists():
        raise CommandFailed(f"no exported optimal trajectory at {traj}: run 'relev recover --case {case.name}' first")
    job = Job(str(case_path(args.case)), args.rig, str(traj.resolve()), args.step, args.replan_samples)
    stem = out / f"robustness_{case.name}"
    # finished samples survive a killed run: the same command resumes them
    partial = stem.with_suffix(".partial.json")
    client = _client(args)
    try:
        res = robustness(job, args.samples, args.seed, lambda fn, items, *a: dask_map(client, fn, items, *a), checkpoint=partial)
    finally:
        close_client(client)
    s = {**res.summary(), "trajectory": str(traj)}
    s["figures"] = [str(f) for f in res.plot(stem, args.pdf)]
    write_json(stem.with_suffix(".json"), {**s, "samples_table": res.rows})
    partial.unlink(missing_ok=True)
    emit(
        args,
        s,
        lambda: "\n".join(
            f"{k}: {v['successes']}/{v['samples_in_rub']} ({100 * v['success_rate']:.0f} %, "
            f"95 % CI {100 * v['ci95'][0]:.0f}-{100 * v['ci95'][1]:.0f} %)"
            for k, v in s["strategies"].items()
        ),
    )
    return s
