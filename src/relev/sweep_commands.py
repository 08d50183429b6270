"""Subcommands of the distributed studies: sweep, atlas, robustness.

``run_*`` takes the rig file (``None``: the embedded Bath rig), the study's
input, the output directory and keyword options and returns the summary;
``cmd_*`` is the subcommand around it. ``scheduler`` is the address of an
existing Dask scheduler (None: a local cluster of ``workers`` processes).
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from relev.analysis.release_and_hold import DESIGN_SEED
from relev.analysis.sweep.atlas import load_atlas
from relev.analysis.sweep.engine import (
    SchedulerUnreachable,
    TableMismatch,
    close_client,
    code_digest,
    dask_map,
    open_client,
    prepare_sweep,
    stored_code,
)
from relev.analysis.sweep.engine import run_sweep as sweep_points
from relev.analysis.sweep.spec import load_spec
from relev.analysis.sweep.table import TableError, meta_path
from relev.command import BadInput, CommandFailed, check_name, emit, out_dir
from relev.defaults import ROBUSTNESS_RECOVERY_DIR, ROBUSTNESS_SAMPLES, ROBUSTNESS_SEED, ROBUSTNESS_STEP_S
from relev.marks import scenario_and_case_marks
from relev.model.output import portable_path, write_json
from relev.model.progress import log
from relev.model.rig import load_rig
from relev.model.trajectory import InputTrajectory
from relev.ocp.case import case_path, load_case
from relev.ocp.recover import check_origin
from relev.ocp.robustness import PERTURBATIONS, Job, robustness


@contextlib.contextmanager
def _cluster(scheduler: str | None, workers: int | None, out: str | Path) -> Iterator[Any]:
    """A Dask client for the work, and ``out`` created once the scheduler has
    answered (a bad address leaves no folder); closed at the end."""
    try:
        client = open_client(scheduler, workers)
    except SchedulerUnreachable as exc:
        raise BadInput(str(exc)) from None
    try:
        out_dir(out)
        yield client
    finally:
        close_client(client)


def run_sweep(
    rig: str | None,
    spec: str | Path,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    pdf: bool = False,
    recompute_stale: bool = False,
) -> dict[str, Any]:
    """The sweep SPEC (name or file) on Dask, resumed from ``out/<spec>.csv``, and its atlas.

    The rig, the SPEC, its optimal trajectories and a stored table are read
    and checked before the Dask cluster starts; a refused one leaves no file.
    With ``recompute_stale`` (``relev results``) a table made by other sources
    of the code is removed and computed again."""
    r = load_rig(rig)
    sp = load_spec(spec, r)
    table = Path(out) / f"{sp.name}.csv"
    try:
        if recompute_stale and table.exists():
            stored = stored_code(table)
            if stored != code_digest():
                log(f"sweep {sp.name}: {table} was made by other code (code {stored}); computing it again")
                table.unlink()
                meta_path(table).unlink(missing_ok=True)
        start = prepare_sweep(sp, r, table)
    except (TableMismatch, TableError) as exc:
        raise BadInput(str(exc)) from None
    out_dir(out, create=False)
    with _cluster(scheduler, workers, out) as client:
        log(f"sweep {sp.name}: {len(sp.points)} points x {len(sp.run.strategies)} strategies on {client}")
        rep = sweep_points(sp, r, start, client, progress=True)
    o = Path(out)
    s = {**rep.summary(), "spec": portable_path(sp.path)}
    atlas = load_atlas(table)
    s["atlas"] = atlas.summary()
    s["figures"] = [str(p) for p in atlas.plot(o / sp.name, pdf, scenario_and_case_marks(rig))]
    write_json(o / f"{sp.name}_summary.json", s)
    return s


def cmd_sweep(args: argparse.Namespace) -> dict[str, Any]:
    check_name("sweep SPEC", args.spec)
    s = run_sweep(args.rig, args.spec, args.out, scheduler=args.scheduler, workers=args.workers, pdf=args.pdf)
    emit(args.json, s, lambda: sweep_text(s))
    return s


def sweep_text(s: dict[str, Any]) -> str:
    return f"{s['n_points']} points, {s['n_computed']} computed now, {s['failed_points']} failed -> {s['table']}"


def run_atlas(rig: str | None, table: str | Path, out: str | Path, *, pdf: bool = False) -> dict[str, Any]:
    """The recoverability atlas drawn from a stored sweep table (CSV)."""
    p = Path(table)
    try:
        atlas = load_atlas(p)
    except TableError as exc:
        raise BadInput(str(exc)) from None
    o = out_dir(out)
    s = atlas.summary()
    s["figures"] = [str(f) for f in atlas.plot(o / p.stem, pdf, scenario_and_case_marks(rig))]
    return s


def cmd_atlas(args: argparse.Namespace) -> dict[str, Any]:
    s = run_atlas(args.rig, args.table, args.out, pdf=args.pdf)
    emit(args.json, s, lambda: atlas_text(s))
    return s


def atlas_text(s: dict[str, Any]) -> str:
    return "\n".join(f"{k}: {v}" for k, v in s["outcome_counts"].items())


def run_robustness(
    rig: str | None,
    case: str | Path,
    out: str | Path,
    *,
    samples: int = ROBUSTNESS_SAMPLES,
    seed: int = ROBUSTNESS_SEED,
    trajectory: str | None = None,
    allow_other_rig: bool = False,
    recovery_dir: str | Path = ROBUSTNESS_RECOVERY_DIR,
    step: float = ROBUSTNESS_STEP_S,
    replan_samples: int = 0,
    without_plan: bool = False,
    perturb: tuple[str, ...] | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    pdf: bool = False,
) -> dict[str, Any]:
    """Success rates of the case's optimal trajectory (``trajectory``, default: the one
    ``relev recover`` exported under ``recovery_dir``; of another rig only with
    ``allow_other_rig``; none with ``without_plan``), the release-and-hold
    strategy and the paper's strategies under ``samples`` seeded
    perturbations (only those in ``perturb``, of
    :data:`relev.ocp.robustness.PERTURBATIONS`, when given: the study is then
    written as ``robustness_<case>_<perturb>``), the first ``replan_samples``
    also re-planned; resumes from its checkpoint.

    The rig, the case and the trajectory are read and checked here, before
    the Dask cluster starts, so a bad one is one message, not an error in
    every worker."""
    if seed == DESIGN_SEED:
        raise BadInput(f"--seed {seed}: the release-and-hold strategy was designed on this seed's samples; evaluate on another")
    r = load_rig(rig)
    c = load_case(case, r)
    traj = None
    if not without_plan:
        traj = Path(trajectory) if trajectory else Path(recovery_dir) / c.name / "optimal_inputs.npz"
        if trajectory and not traj.is_file():
            raise BadInput(f"--trajectory: {traj}: {'is a directory' if traj.is_dir() else 'file not found'}")
        if not traj.exists():
            raise CommandFailed(
                f"no exported optimal trajectory at {traj}: run 'relev recover --case {c.name}' (it writes "
                f"out/recover/{c.name}/optimal_inputs.npz), pass --trajectory FILE "
                f"(the committed one: results/recovery/{c.name}/optimal_inputs.npz), or --without-plan"
            )
        check_origin(c, InputTrajectory.read(traj, r, allow_other_rig))
    o = out_dir(out, create=False)
    kinds = PERTURBATIONS if perturb is None else tuple(perturb)
    plan = None if traj is None else str(traj.resolve())
    job = Job(str(case_path(case)), rig, plan, step, replan_samples, allow_other_rig, kinds)
    stem = o / (f"robustness_{c.name}" if perturb is None else f"robustness_{c.name}_{'+'.join(kinds)}")
    # finished samples survive a killed run: the same command resumes them
    partial = stem.with_suffix(".partial.json")
    with _cluster(scheduler, workers, out) as client:
        res = robustness(job, samples, seed, lambda fn, items, *a: dask_map(client, fn, items, *a), checkpoint=partial)
    s = {**res.summary(), "trajectory": None if traj is None else str(traj)}
    s["figures"] = [str(f) for f in res.plot(stem, pdf)]
    write_json(stem.with_suffix(".json"), {**s, "samples_table": res.rows})
    partial.unlink(missing_ok=True)
    return s


def cmd_robustness(args: argparse.Namespace) -> dict[str, Any]:
    check_name("case", args.case, "--case")
    s = run_robustness(
        args.rig,
        args.case,
        args.out,
        samples=args.samples,
        seed=args.seed,
        trajectory=args.trajectory,
        allow_other_rig=args.allow_other_rig,
        recovery_dir=args.recovery_dir,
        step=args.step,
        replan_samples=args.replan_samples,
        without_plan=args.without_plan,
        perturb=args.perturb,
        scheduler=args.scheduler,
        workers=args.workers,
        pdf=args.pdf,
    )
    emit(args.json, s, lambda: robustness_text(s))
    return s


def robustness_text(s: dict[str, Any]) -> str:
    lines = [
        f"{k}: {v['successes']}/{v['samples_in_rub']} ({100 * v['success_rate']:.0f} %, "
        f"95 % CI {100 * v['ci95'][0]:.0f}-{100 * v['ci95'][1]:.0f} %)"
        for k, v in s["strategies"].items()
    ]
    for band, rates in (s.get("by_free_orbit_margin") or {}).items():
        counts = ", ".join(f"{k} {v['successes']}/{v['samples_in_rub']}" for k, v in rates.items())
        lines.append(f"contact-free orbit radius / clearance {band}: {counts}")
    return "\n".join(lines)
