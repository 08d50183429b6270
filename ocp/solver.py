"""Solving the recovery NLP: a Scholtes homotopy on FATROP and IPOPT (MUMPS).

The relaxation bound ``sigma`` of ``lambda * gap <= sigma`` goes from
``sigma_start`` down to ``sigma_end`` by ``sigma_factor`` per stage (nosnoc's
defaults: 1 to 1e-8 by 0.1). Only the bounds of the complementarity rows
change between stages, so each solver is built once, and each stage starts
from the previous primal and dual solution. By default (``hybrid``) FATROP
solves the first, long stage from the initial guess and IPOPT the rest
(:mod:`relev.ocp.solver_calls`). Once a stage at or below
:attr:`SolverOptions.polish_from_sigma` has converged, one solve with each
node's contact fixed closes the homotopy if it converges
(:mod:`relev.ocp.polish`); otherwise the stages go on.

With an orbit hold (:attr:`relev.ocp.case.Case.orbit_hold_revolutions`) or
integral-current rows
(:attr:`relev.ocp.case.Case.terminal_integral_current_tolerance_a`) the
homotopy runs twice: without them from the initial guess down to
:attr:`SolverOptions.hold_sigma_start`, then with them from that solution;
with both, the hold alone gets one stage at that sigma in between.
``docs/solver.md`` gives the reasons for these choices.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from relev.model.progress import log, ticking
from relev.ocp.interrupts import interrupt_guard
from relev.ocp.nlp import DISP_SCALE_M, FORCE_SCALE_N, RecoveryNlp
from relev.ocp.polish import fixed_contact_bounds
from relev.ocp.solution import OcpSolution, Stage, complementarity_residuals, complementary
from relev.ocp.solver_calls import StageRun, attempt, barrier_rule, make_solver, solver_kind, stopped_words
from relev.ocp.solver_options import RESIDUAL_GOAL_M, RESIDUAL_GOAL_N, SolverOptions, options_for

WORST_REPORTED = 4
"""Constraint groups reported for a failed stage (``worst_violations``)."""


def solve(
    nlp: RecoveryNlp,
    z0: np.ndarray,
    opts: SolverOptions,
    warm_start: bool = False,
    multipliers: tuple[np.ndarray, np.ndarray] | None = None,
) -> OcpSolution:
    """Run the homotopy from ``z0``.

    Without hold conditions, one homotopy. With an orbit hold or
    integral-current rows, first without them down to ``hold_sigma_start``,
    then (IPOPT) with them from that solution to ``sigma_end``; with both,
    one stage with the hold alone comes in between, since each condition is
    hard to meet from far away.

    Parameters
    ----------
    nlp
        The NLP (:func:`relev.ocp.problem.build_nlp`).
    z0
        Scaled start point (:meth:`relev.ocp.nlp.RecoveryNlp.scaled_guess`).
    opts
        Solver and homotopy settings.
    warm_start
        ``z0`` is near a solution (a solved trajectory's simulation): one
        IPOPT homotopy from ``hold_sigma_start`` with every condition in place.
    multipliers
        With ``warm_start``: ``(lam_g, lam_x)`` to start from, such as those of
        a solution of the same NLP from another initial state
        (:attr:`OcpSolution.lam_g`); without them IPOPT starts its
        multipliers afresh.

    Returns
    -------
    OcpSolution
        Every stage run. A stage that fails ends the homotopy, and the
        solution is then unconverged: never exported.

    Raises
    ------
    KeyboardInterrupt
        On Ctrl-C, as soon as the solver returns (:mod:`relev.ocp.interrupts`).
    """
    with interrupt_guard():
        return _solve(nlp, z0, opts, warm_start, multipliers)


def _solve(
    nlp: RecoveryNlp, z0: np.ndarray, opts: SolverOptions, warm_start: bool, multipliers: tuple[np.ndarray, np.ndarray] | None
) -> OcpSolution:
    if multipliers is not None and not warm_start:
        raise ValueError("multipliers start a warm homotopy: pass warm_start=True with them")
    # a held homotopy starts from a solution, or from a solved trajectory's
    # simulation: there the adaptive rule is the faster (docs/solver.md)
    held_opts = replace(opts, solver="ipopt", sigma_start=opts.hold_sigma_start, cold_monotone=False)
    if warm_start:
        return _homotopy(nlp, z0, held_opts, held=nlp.holds, multipliers=multipliers)
    if not nlp.holds:
        return _homotopy(nlp, z0, opts)
    start = f"from sigma = {opts.hold_sigma_start:.0e}"
    first_opts = replace(opts, sigma_end=max(opts.hold_sigma_start, opts.sigma_end))
    held_steps: list[tuple[RecoveryNlp, SolverOptions, str]] = []
    if nlp.orbit_hold.size and nlp.integral_rows.size:
        hold_only = replace(held_opts, sigma_end=opts.hold_sigma_start)
        held_steps.append((nlp.without_integral_current(), hold_only, f"ocp: now holding the orbit at the end, {start}"))
    held_steps.append((nlp, held_opts, f"ocp: now with every terminal condition (orbit hold, integral currents), {start}"))
    sol = _homotopy(nlp.without_orbit_hold(), z0, first_opts)
    for problem, o, message in held_steps:
        if not sol.stages or not all(s.success for s in sol.stages):
            break
        if opts.progress:
            log(message)
        part = _homotopy(problem, sol.z, o, held=True)
        sol = replace(
            part,
            stages=sol.stages + part.stages,
            build_time_s=sol.build_time_s + part.build_time_s,
            solver_builds=sol.solver_builds + part.solver_builds,
            solve_time_s=sol.solve_time_s + part.solve_time_s,
        )
    return sol


def _homotopy(
    nlp: RecoveryNlp,
    z0: np.ndarray,
    opts: SolverOptions,
    held: bool = False,
    multipliers: tuple[np.ndarray, np.ndarray] | None = None,
) -> OcpSolution:
    sigmas = opts.sigmas()
    label = "ocp held stage" if held else "ocp stage"
    solvers = _Solvers(nlp, opts)
    lam_g, lam_x = (None, None) if multipliers is None else (np.asarray(m, dtype=float).copy() for m in multipliers)
    warm = lam_g is not None
    with ticking("ocp: building the solver", enabled=opts.progress):
        first = solver_kind(opts, sigmas[0])
        solvers(first, warm, barrier_rule(opts, first, sigmas[0], warm) == "monotone", opts.max_iter)
    build = solvers.builds[0]["time_s"]
    n_var = int(nlp.nlp["x"].numel())
    n_con = int(nlp.nlp["g"].numel())
    if opts.progress:
        log(f"ocp: {n_var} variables, {n_con} constraints, built in {build:.1f} s; homotopy {len(sigmas)} stages")
    z = np.asarray(z0, dtype=float).copy()
    stages: list[Stage] = []
    solve_time = 0.0
    ubg = nlp.ubg.copy()
    for k, sigma in enumerate(sigmas):
        ubg[nlp.comp_rows] = sigma
        kinds = [solver_kind(opts, sigma)]
        if kinds[0] == "fatrop" and opts.solver == "hybrid":
            kinds.append("ipopt")
        bounds = (nlp.lbx, nlp.ubx, nlp.lbg, ubg)
        run = attempt(kinds, (z, lam_g, lam_x), bounds, sigma, solvers, f"{label} {k + 1}", opts)
        solve_time += run.time_s
        if run.res is not None:
            z, lam_g, lam_x = run.point()
        stage = _stage(nlp, z, run, sigma, held)
        stages.append(stage)
        _log_stage(f"{label} {k + 1}", stage, z, nlp, opts)
        if not stage.success:
            worst = nlp.violations(z, sigma)[:WORST_REPORTED]
            stage.worst_violations = [{"constraints": g, "violation": v, "node_time_s": t} for g, v, t in worst]
            if opts.progress:
                log(f"{label} {k + 1}: where it stopped: " + "; ".join(f"{g} {v:.3g} at {t * 1e3:.2f} ms" for g, v, t in worst))
            break
        if _polishes(opts, sigma, k, sigmas):
            polish_opts = replace(opts, max_iter=min(opts.polish_max_iter, opts.max_iter))
            start = (z, lam_g, lam_x)
            run, polished, point = _closing_solve(nlp, start, sigma, solvers, f"{label} {k + 1} polish", polish_opts, held)  # type: ignore[arg-type]
            solve_time += run.time_s
            polished_ok = polished.success and complementary(polished)
            if opts.progress:
                words = "converged" if polished_ok else f"did not close the homotopy ({run.status})"
                log(f"{label} {k + 1}: contact fixed at each node, {words} in {run.iterations} it, {run.time_s:.1f} s")
            if polished_ok:
                z, lam_g, lam_x = point
                stages.append(polished)
                _log_stage(f"{label} {k + 1} polish", polished, z, nlp, opts)
                break
    return _solution(nlp, stages, (z, lam_g, lam_x), solvers.builds, solve_time)


def solve_contact_fixed(
    nlp: RecoveryNlp, z0: np.ndarray, opts: SolverOptions, multipliers: tuple[np.ndarray, np.ndarray]
) -> OcpSolution:
    """One IPOPT solve with each node's contact fixed as at ``z0``
    (:mod:`relev.ocp.polish`), from ``z0`` and ``multipliers``: the
    homotopy's closing solve on its own, such as a re-plan from a solution
    of the same NLP (:mod:`relev.ocp.replan`). Its one stage has
    ``active_set_fixed``; a converged solve is exactly complementary."""
    solvers = _Solvers(nlp, opts)
    # the closing solve's barrier rule: that of the stage it follows
    sigma = opts.polish_from_sigma if opts.polish_from_sigma is not None else opts.hold_sigma_start
    start = (np.asarray(z0, dtype=float), *(np.asarray(m, dtype=float) for m in multipliers))
    with interrupt_guard():
        run, stage, point = _closing_solve(nlp, start, sigma, solvers, "ocp contact fixed", opts, False)  # type: ignore[arg-type]
    _log_stage("ocp contact fixed", stage, point[0], nlp, opts)
    return _solution(nlp, [stage], point, solvers.builds, run.time_s)


class _Solvers:
    """The solvers of one solve, each built (or loaded) once, with a record
    of each build (:attr:`OcpSolution.solver_builds`); called as
    :func:`relev.ocp.solver_calls.attempt` asks for a solver."""

    def __init__(self, nlp: RecoveryNlp, opts: SolverOptions) -> None:
        self.nlp, self.opts = nlp, opts
        self.by_key: dict[tuple[str, bool, bool, int], ca.Function] = {}
        self.builds: list[dict[str, Any]] = []

    def __call__(self, kind: str, warm: bool, monotone: bool, max_iter: int) -> ca.Function:
        key = (kind, warm, monotone, max_iter)
        if key not in self.by_key:
            t = time.perf_counter()
            self.by_key[key], source = make_solver(self.nlp, replace(self.opts, max_iter=max_iter), kind, warm, monotone)
            took_s = time.perf_counter() - t
            how = source or "built"
            self.builds.append({"solver": kind, "warm": warm, "cached": bool(source), "source": how, "time_s": took_s})
        return self.by_key[key]


def _closing_solve(
    nlp: RecoveryNlp,
    start: tuple[np.ndarray, np.ndarray, np.ndarray],
    sigma: float,
    solvers: _Solvers,
    label: str,
    opts: SolverOptions,
    held: bool,
) -> tuple[StageRun, Stage, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """One IPOPT solve from ``start`` with each node's contact fixed as at
    ``start[0]``, with the barrier rule of a stage at ``sigma``: the run, its
    stage (``active_set_fixed``) and its point (``start`` if it never returned)."""
    run = attempt(["ipopt"], start, fixed_contact_bounds(nlp, start[0]), sigma, solvers, label, opts)
    point = run.point() if run.res is not None else start
    stage = _stage(nlp, point[0], run, 0.0, held)
    stage.active_set_fixed = True
    return run, stage, point


def _solution(
    nlp: RecoveryNlp,
    stages: list[Stage],
    point: tuple[np.ndarray, np.ndarray | None, np.ndarray | None],
    builds: list[dict[str, Any]],
    solve_time: float,
) -> OcpSolution:
    z, lam_g, lam_x = point
    x, lam_n, u = nlp.unscale(z)
    n_var, n_con = int(nlp.nlp["x"].numel()), int(nlp.nlp["g"].numel())
    build = sum(b["time_s"] for b in builds)
    return OcpSolution(
        stages, z, x, lam_n, u, nlp.times_s, build, solve_time, n_var, n_con, nlp.gaps(x, lam_n), builds, lam_g, lam_x
    )


def _stage(nlp: RecoveryNlp, z: np.ndarray, run: StageRun, sigma: float, held: bool) -> Stage:
    x, lam_n, _ = nlp.unscale(z)
    r_n, r_m = complementarity_residuals(lam_n, nlp.gaps(x, lam_n))
    return Stage(
        sigma=sigma,
        status=run.status,
        success=run.ok,
        iterations=run.iterations,
        time_s=run.time_s,
        objective=float(np.asarray(run.res["f"]).reshape(-1)[0]) if run.res is not None else math.nan,
        complementarity_residual_N=r_n,
        complementarity_residual_m=r_m,
        solver=run.kind,
        barrier=run.barrier,
        orbit_hold=held,
        integral_current=bool(nlp.integral_rows.size),
        evaluation_time_s=run.evaluation_time_s,
        regularised_iterations=run.regularised_iterations,
    )


def _log_stage(label: str, stage: Stage, z: np.ndarray, nlp: RecoveryNlp, opts: SolverOptions) -> None:
    if not opts.progress:
        return
    peak = float(np.max(nlp.unscale(z)[1]))
    log(
        f"{label}: sigma={stage.sigma:.0e} {' '.join(filter(None, (stage.solver, stage.barrier)))} "
        f"{'converged' if stage.success else stopped_words(stage.status, stage.iterations, opts)} "
        f"in {stage.iterations} it, {stage.time_s:.1f} s; "
        f"peak {peak:.0f} N; complementarity {stage.complementarity_residual_N:.2g} N / "
        f"{stage.complementarity_residual_m:.2g} m"
    )


def _polishes(opts: SolverOptions, sigma: float, k: int, sigmas: list[float]) -> bool:
    """Whether the homotopy tries to close with the contact fixed after the stage ``k`` at ``sigma``."""
    return (
        opts.polish_from_sigma is not None
        and opts.solver != "fatrop"
        and sigma <= opts.polish_from_sigma * (1 + 1e-9)
        and k < len(sigmas) - 1
    )


__all__ = [
    "DISP_SCALE_M",
    "FORCE_SCALE_N",
    "RESIDUAL_GOAL_M",
    "RESIDUAL_GOAL_N",
    "OcpSolution",
    "SolverOptions",
    "Stage",
    "options_for",
    "solve",
    "solve_contact_fixed",
]
