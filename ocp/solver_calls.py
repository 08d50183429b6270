"""Building the recovery NLP's solvers and running one homotopy stage on them.

A stage runs FATROP in a watched child process (:mod:`relev.ocp.isolated`)
or IPOPT in the process itself, with each solver built once or loaded from
the cache (:mod:`relev.ocp.solver_cache`); with ``hybrid`` a failed FATROP
stage is retried with IPOPT from the same point.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from relev.model.progress import log
from relev.ocp import isolated
from relev.ocp.interrupts import check as check_interrupt
from relev.ocp.nlp import RecoveryNlp
from relev.ocp.solver_cache import SOURCE_WORDS, cached_nlpsol
from relev.ocp.solver_options import INERTIA_FREE_TOL, WARM_ADAPTIVE_MU_INIT, WARM_MU_INIT, SolverOptions
from relev.ocp.solver_progress import SOLVER_PRINT_LEVEL, IterationWatch


def solver_kind(opts: SolverOptions, sigma: float) -> str:
    """The solver of a stage at ``sigma``: with ``hybrid``, FATROP down to ``fatrop_down_to_sigma``, IPOPT below."""
    if opts.solver == "hybrid":
        return "fatrop" if sigma >= opts.fatrop_down_to_sigma * (1 - 1e-9) else "ipopt"
    return opts.solver


def _monotone(opts: SolverOptions, sigma: float, warm: bool) -> bool:
    if not warm:
        return opts.cold_monotone
    return sigma >= opts.monotone_down_to_sigma * (1 - 1e-9)


def barrier_rule(opts: SolverOptions, kind: str, sigma: float, warm: bool) -> str:
    """IPOPT's barrier rule for a stage (``monotone`` or ``adaptive``); empty for FATROP, which has its own."""
    if kind != "ipopt":
        return ""
    return "monotone" if _monotone(opts, sigma, warm) else "adaptive"


def _watched(opts: SolverOptions, kind: str = "ipopt") -> bool:
    """Whether a stage's iteration table is read: for progress, and for
    FATROP always, whose stalls are seen in it (unless the solvers' own output is on)."""
    return (opts.progress or kind == "fatrop") and opts.print_level == 0


def _print_level(opts: SolverOptions, kind: str = "ipopt") -> int:
    return SOLVER_PRINT_LEVEL if _watched(opts, kind) else opts.print_level


def _fatrop_trouble(watch: IterationWatch, opts: SolverOptions) -> str | None:
    """Why a running FATROP stage must be stopped, if it must: no new
    iteration for ``fatrop_stall_s``, or a dual infeasibility past
    ``fatrop_dual_limit`` (it has never come back from there)."""
    if watch.idle_s() > opts.fatrop_stall_s:
        return isolated.STALLED
    if watch.last is not None and watch.last[3] > opts.fatrop_dual_limit:
        return isolated.DIVERGED
    return None


def stopped_words(status: str, iterations: int, opts: SolverOptions) -> str:
    """A stage's end in words: a cap reached is said so."""
    if iterations >= opts.max_iter or "Maximum_Iterations" in status:
        return f"reached its iteration cap of {opts.max_iter} ({status})"
    if "Wall_Time" in status:
        return f"reached its wall-time cap ({status})"
    if status == isolated.STALLED:
        return f"stalled: no new iteration in {opts.fatrop_stall_s:.0f} s"
    if status == isolated.DIVERGED:
        return f"diverged: dual infeasibility above {opts.fatrop_dual_limit:.0e}"
    return status


def make_solver(nlp: RecoveryNlp, opts: SolverOptions, kind: str, warm: bool, monotone: bool = False) -> tuple[ca.Function, str]:
    """A FATROP (stage-structured Riccati) or IPOPT (MUMPS) solver of the NLP;
    ``monotone`` for an IPOPT stage with a monotone barrier parameter.
    Also where it came from (:func:`relev.ocp.solver_cache.cached_nlpsol`: ``""`` when built)."""
    if kind == "fatrop":
        st = nlp.structure
        fopts: dict[str, Any] = {"print_level": _print_level(opts, kind), "tol": opts.tol, "max_iter": opts.max_iter}
        if warm:
            fopts["mu_init"] = WARM_MU_INIT
        return _nlpsol(
            nlp,
            opts,
            opts.cache_dir,
            "fatrop",
            {
                "structure_detection": "manual",
                "N": st["N"],
                "nx": st["nx"],
                "nu": st["nu"],
                "ng": st["ng"],
                "expand": True,
                "print_time": 0,
                "fatrop": fopts,
            },
        )
    ipopt = {
        "ipopt.linear_solver": opts.linear_solver,
        "ipopt.mumps_pivot_order": opts.mumps_pivot_order,
        "ipopt.mumps_scaling": opts.mumps_scaling,
        "ipopt.print_level": _print_level(opts),
        "ipopt.sb": "yes",
        "ipopt.tol": opts.tol,
        "ipopt.acceptable_tol": 10 * opts.tol,
        "ipopt.max_iter": opts.max_iter,
        "ipopt.mu_strategy": "adaptive",
        "ipopt.bound_relax_factor": 0.0,
        "print_time": 0,
        "expand": opts.ipopt_derivatives == "expand",
    }
    if opts.inertia_free:
        ipopt["ipopt.neg_curv_test_tol"] = INERTIA_FREE_TOL
    if opts.max_wall_time_s is not None:
        ipopt["ipopt.max_wall_time"] = float(opts.max_wall_time_s)
    if warm:
        push = opts.warm_start_push
        ipopt.update(
            {
                "ipopt.warm_start_init_point": "yes",
                "ipopt.mu_init": WARM_ADAPTIVE_MU_INIT,
                "ipopt.warm_start_bound_push": push,
                "ipopt.warm_start_mult_bound_push": push,
                "ipopt.warm_start_slack_bound_push": push,
            }
        )
    if monotone:
        # from a guess, IPOPT's own first barrier parameter (0.1)
        ipopt["ipopt.mu_strategy"] = "monotone"
        if warm:
            ipopt["ipopt.mu_init"] = WARM_MU_INIT
    if opts.ipopt_derivatives == "stagewise":
        # built in about a second, sooner than the cache loads a solver (5-6 s on m22g)
        return _nlpsol(nlp, opts, None, "ipopt", ipopt, derivatives=lambda: nlp.stagewise_derivatives)
    return _nlpsol(nlp, opts, opts.cache_dir, "ipopt", ipopt)


def _nlpsol(
    nlp: RecoveryNlp,
    opts: SolverOptions,
    directory: Path | None,
    plugin: str,
    options: dict[str, Any],
    derivatives: Callable[[], dict[str, ca.Function]] | None = None,
) -> tuple[ca.Function, str]:
    """The solver, from the cache in ``directory`` (``None``: no cache) when it
    was built before; says which on stderr. ``derivatives`` makes the solver
    options that are functions, when the solver is built (and timed with it)."""
    t = time.perf_counter()
    solver, source = cached_nlpsol("recovery", plugin, nlp.nlp, options, directory, opts.keep_solvers, derivatives)
    if opts.progress:
        built = "built and cached" if directory is not None else "built"
        how = SOURCE_WORDS.get(source, built)
        log(f"ocp: {plugin} solver {how} in {time.perf_counter() - t:.1f} s")
    return solver, source


@dataclass
class StageRun:
    """One stage's solve: what it returned (``None``: stopped before it
    returned) and its cost, over every solver tried."""

    res: dict[str, Any] | None
    status: str
    ok: bool
    kind: str
    barrier: str
    iterations: int
    time_s: float
    evaluation_time_s: float
    regularised_iterations: int = 0

    def point(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return tuple(np.asarray(self.res[key]).ravel() for key in ("x", "lam_g", "lam_x"))  # type: ignore[index]


def attempt(
    kinds: list[str],
    start: tuple[np.ndarray, np.ndarray | None, np.ndarray | None],
    bounds: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    sigma: float,
    solver_for: Any,
    label: str,
    opts: SolverOptions,
) -> StageRun:
    """Solve from ``start`` (``z``, multipliers or ``None``) within ``bounds``
    (``lbx, ubx, lbg, ubg``) with each of ``kinds`` in turn until one converges."""
    z, lam_g, lam_x = start
    lbx, ubx, lbg, ubg = bounds
    total, iters, evals, regularised = 0.0, 0, 0.0, 0
    for kind in kinds:
        args: dict[str, Any] = {"x0": z, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        if lam_g is not None:
            args["lam_g0"] = lam_g
            args["lam_x0"] = lam_x
        warm = lam_g is not None
        barrier = barrier_rule(opts, kind, sigma, warm)
        solver = solver_for(kind, warm, barrier == "monotone", opts.max_iter)
        ts = time.perf_counter()
        watch = IterationWatch(f"{label} ({kind})", opts.progress_every_s, _watched(opts, kind), opts.progress)
        with watch:
            if kind == "fatrop":
                stop = lambda w=watch: _fatrop_trouble(w, opts)  # noqa: E731
                res, st = isolated.call(solver, args, stop=stop, max_wall_s=opts.max_wall_time_s)
            else:
                res, st = solver(**args), solver.stats()
        # a stage stopped by Ctrl-C returns like a failed one: stop the run, not the stage
        check_interrupt()
        dt = time.perf_counter() - ts
        total += dt
        # a solve stopped before it returned: its iterations are those the table showed
        n_it = int(st["iter_count"]) if res is not None else watch.iterations
        iters += n_it
        regularised += watch.regularised
        evals += sum(float(v) for key, v in st.items() if key.startswith("t_wall_nlp_"))
        status = str(st["return_status"])
        ok = bool(st.get("success")) or status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        if ok or kind == kinds[-1]:
            break
        if opts.progress:
            log(f"{label}: {kind} {stopped_words(status, n_it, opts)} after {n_it} iterations, {dt:.1f} s; retrying with IPOPT")
    return StageRun(res, status, ok, kind, barrier, iters, total, evals, regularised)
