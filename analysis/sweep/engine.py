"""Running a sweep on Dask: a local cluster by default, or an existing one.

Points go to the workers as independent tasks; each finished point is
stored at once (the table is rewritten atomically), so a killed sweep
resumes where it stopped: points already in the table are not sent again.
Every point is computed from its own parameters alone, in a single-threaded
worker, so the table does not depend on the number or order of workers. A
table resumes only with the SPEC, the rig and the code (the model's and the
analyses' sources, :data:`CODE_PACKAGES`) that began it; a complete table of
other code is read as it is, and keeps its code's digest.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from relev.analysis.sweep.point import OptimalRef, evaluate
from relev.analysis.sweep.spec import SweepSpec
from relev.analysis.sweep.table import read_meta, read_table, write_meta, write_table
from relev.model.output import portable_path
from relev.model.progress import Progress
from relev.model.provenance import package_digest
from relev.model.rig import Rig

CONNECT_TIMEOUT_S = 10.0
CODE_PACKAGES = ("relev.model", "relev.analysis")
"""The packages whose sources a sweep's points are computed by (their digest is kept with the table)."""


def code_digest() -> str:
    """The digest of :data:`CODE_PACKAGES`' sources (:func:`relev.model.provenance.package_digest`)."""
    return package_digest(*CODE_PACKAGES)


def stored_code(table: str | Path) -> str | None:
    """The code digest a stored table was made by (None without one)."""
    meta = read_meta(table)
    return None if meta is None else meta.get("code_hash")


class SchedulerUnreachable(RuntimeError):
    """No Dask scheduler answered at the given address in time."""


class TableMismatch(RuntimeError):
    """The table on disk was made by another SPEC, rig or version of the code."""


class CodeMismatch(TableMismatch):
    """The table on disk was made by other sources of :data:`CODE_PACKAGES`."""


def open_client(scheduler: str | None = None, workers: int | None = None, timeout_s: float = CONNECT_TIMEOUT_S) -> Any:
    """A Dask client: to ``scheduler`` if given, else to a new ``LocalCluster``
    with one single-threaded worker process per core (or ``workers``).

    Parameters
    ----------
    scheduler
        Address of a running scheduler (``tcp://host:8786``).
    workers
        Worker processes of a local cluster (default: one per core).
    timeout_s
        How long to wait for ``scheduler`` to answer (s).

    Returns
    -------
    distributed.Client
        Close it with :func:`close_client` (which closes a local cluster too).

    Raises
    ------
    SchedulerUnreachable
        No scheduler answered at ``scheduler`` within ``timeout_s``.
    """
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError) as exc:
            raise SchedulerUnreachable(f"no Dask scheduler answered at {scheduler} within {timeout_s:g} s ({exc})") from None
    n = (os.cpu_count() or 1) if workers is None else workers
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster)


def close_client(client: Any) -> None:
    """Close a client of :func:`open_client` and the local cluster it started, if any."""
    cluster = getattr(client, "cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


def dask_map(client: Any, fn: Callable[..., Any], items: Iterable[Any], *args: Any) -> Iterator[tuple[int, Any]]:
    """``(index, fn(item, *args))`` as the tasks finish, in any order."""
    from dask.distributed import as_completed

    futures = {client.submit(fn, it, *args, pure=False): k for k, it in enumerate(items)}
    for fut in as_completed(futures):
        yield futures[fut], fut.result()


@dataclass
class SweepReport:
    """What one :func:`run_sweep` did: the table (CSV), the SPEC's point count,
    the points stored before it, the keys of those it computed, how many
    of them failed, and its wall time (s)."""

    table: str
    n_points: int
    stored_before: int
    computed: list[str] = field(default_factory=list)
    failed: int = 0
    wall_time_s: float = 0.0

    def summary(self) -> dict[str, Any]:
        return {
            "table": self.table,
            "n_points": self.n_points,
            "stored_before": self.stored_before,
            "computed_points": self.computed,
            "n_computed": len(self.computed),
            "failed_points": self.failed,
            "wall_time_s": self.wall_time_s,
            "points_per_minute": 60 * len(self.computed) / self.wall_time_s if self.wall_time_s > 0 else None,
        }


@dataclass
class SweepStart:
    """What a sweep resumes from, read and checked before any worker starts:
    the rows already stored and the optimal trajectories of the SPEC."""

    table: Path
    meta: dict[str, Any]
    rows: list[dict[str, Any]]
    optimal: tuple[OptimalRef, ...]


def prepare_sweep(spec: SweepSpec, rig: Rig, table: str | Path) -> SweepStart:
    """Check that ``table`` (if it exists) belongs to ``spec`` and ``rig`` and
    read it, and read the SPEC's optimal trajectories; writes nothing.

    Raises
    ------
    TableMismatch
        The table was made by another SPEC or rig, or (:class:`CodeMismatch`) is
        not complete and was made by other sources of the model or the analyses.
    relev.analysis.sweep.table.TableError
        The table cannot be read.
    relev.model.trajectory.TrajectoryError
        An optimal trajectory is refused.
    """
    table = Path(table)
    code = code_digest()
    meta = {
        "spec": portable_path(spec.path),
        "spec_hash": spec.text_hash,
        "rig": rig.name,
        "rig_hash": rig.hash,
        "code_hash": code,
    }
    rows: list[dict[str, Any]] = []
    if table.exists():
        old = read_meta(table)
        if old is not None and (old.get("spec_hash"), old.get("rig_hash")) != (spec.text_hash, rig.hash):
            raise TableMismatch(
                f"{table} was made by another SPEC or rig (spec {old.get('spec_hash')}, rig {old.get('rig_hash')}); "
                "use another --out or remove it"
            )
        rows = read_table(table)
        if old is not None and old.get("code_hash") != code:
            done = {r["point_key"] for r in rows}
            if any(p.key not in done for p in spec.points):
                # points computed by other sources would mix two versions of the physics in one table
                raise CodeMismatch(
                    f"{table} was made by another version of relev's model or analyses (code "
                    f"{old.get('code_hash')}, now {code}) and is not complete; use another --out or remove it "
                    "to compute it again"
                )
            # complete: nothing is computed, and the rows keep the code that made them
            meta["code_hash"] = old.get("code_hash")
    optimal = tuple(OptimalRef.read(p, rig) for p in spec.run.optimal_trajectories)
    return SweepStart(table, meta, rows, optimal)


def run_sweep(
    spec: SweepSpec,
    rig: Rig,
    table: str | Path | SweepStart,
    client: Any,
    progress: bool = True,
    on_stored: Callable[[int], None] | None = None,
) -> SweepReport:
    """Run the points of ``spec`` not yet in ``table`` on ``client``
    (``table``: a path, or its :func:`prepare_sweep` already done).

    Each finished point's rows (one per strategy: outcome, peak contact force
    in N, ...) are stored in the table at once, so a run stopped part-way
    resumes from it.

    Parameters
    ----------
    spec, rig
        The SPEC and the rig it was read against.
    table
        The CSV table (created if missing), or :func:`prepare_sweep` of it.
    client
        A Dask client (:func:`open_client`).
    progress
        A progress line per point on stderr.
    on_stored
        Called with the count of points computed so far after each is stored.

    Returns
    -------
    SweepReport
    """
    t_start = time.perf_counter()
    start = table if isinstance(table, SweepStart) else prepare_sweep(spec, rig, table)
    table, rows = start.table, list(start.rows)
    # the side file is written once the sweep is certain to start: a refused
    # SPEC or table leaves nothing behind
    write_meta(table, start.meta)
    done = {r["point_key"] for r in rows}
    pending = [p for p in spec.points if p.key not in done]
    report = SweepReport(str(table), len(spec.points), len(done))
    optimal = start.optimal
    prog = Progress(f"sweep {spec.name}", len(pending), "points", progress)
    prog.update(0, f"{len(done)} already stored")
    for k, (_, new) in enumerate(dask_map(client, evaluate, pending, spec.run, rig.path, optimal)):
        rows += new
        write_table(table, rows, spec.run.strategies)
        report.computed.append(new[0]["point_key"])
        report.failed += any(r["outcome"] == "error" for r in new)
        prog.update(k + 1, f"{k + 1} done, {report.failed} failed")
        if on_stored is not None:
            on_stored(k + 1)
    if not pending and not table.exists():
        write_table(table, rows, spec.run.strategies)
    prog.close(f"{len(report.computed)} computed, {report.failed} failed")
    report.wall_time_s = time.perf_counter() - t_start
    return report
