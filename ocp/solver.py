"""Solving the recovery NLP: a Scholtes homotopy on FATROP and IPOPT (MUMPS).

The relaxation bound ``sigma`` of ``lambda * gap <= sigma`` goes from
``sigma_start`` down to ``sigma_end`` by ``sigma_factor`` per stage (nosnoc's
defaults: 1 to 1e-8 by 0.1). Only the bounds of the complementarity rows
change between stages, so each solver is built once, and each stage starts
from the previous primal and dual solution. By default (``hybrid``) FATROP
solves the first, long stage from the initial guess and IPOPT the rest.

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
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from relev.model.progress import log, ticking
from relev.ocp import isolated
from relev.ocp.interrupts import check as check_interrupt
from relev.ocp.interrupts import interrupt_guard
from relev.ocp.polish import fixed_contact_bounds
from relev.ocp.problem import DISP_SCALE_M, FORCE_SCALE_N, RecoveryNlp
from relev.ocp.solver_cache import cached_nlpsol, default_cache_dir
from relev.ocp.solver_progress import SOLVER_PRINT_LEVEL, IterationWatch

WARM_MU_INIT = 1e-6
"""FATROP's barrier parameter on a warm start, and IPOPT's on a monotone warm stage."""
WARM_ADAPTIVE_MU_INIT = 1e-4
"""IPOPT's initial barrier parameter on an adaptive warm stage."""
RESIDUAL_GOAL_N = 1.0
RESIDUAL_GOAL_M = 10e-9
"""A converged solution is complementary within 1 N or 10 nm at every node."""
WORST_REPORTED = 4
"""Constraint groups reported for a failed stage (``worst_violations``)."""


@dataclass(frozen=True)
class SolverOptions:
    """FATROP, IPOPT and homotopy settings (from the case file when built by :func:`options_for`)."""

    sigma_start: float = 1.0
    sigma_end: float = 1e-8
    sigma_factor: float = 0.1
    tol: float = 1e-6
    max_iter: int = 300
    linear_solver: str = "mumps"
    mumps_pivot_order: int = 4
    """MUMPS's fill-reducing ordering: 4 is PORD, the fastest on this NLP
    (``python benchmarks/ocp.py --compare-linear`` compares them)."""
    mumps_scaling: int = 0
    """MUMPS's own row/column scaling; 0 is none: the NLP is scaled by hand (kN, 0.1 mm)."""
    print_level: int = 0
    """The solvers' own output (0: none); with ``progress`` their iteration
    table is read instead and summarised on stderr (:mod:`relev.ocp.solver_progress`)."""
    progress: bool = True
    progress_every_s: float = 10.0
    """The interval between a running stage's progress lines."""
    solver: str = "hybrid"
    fatrop_down_to_sigma: float = 1.0
    """With ``hybrid``: FATROP for the stages with sigma at or above this (the
    first, long one from the initial guess, where its Riccati step is the
    cheaper), IPOPT below it, where FATROP carries the homotopy poorly. A
    failed FATROP stage is retried with IPOPT from the same point."""
    hold_sigma_start: float = 1e-2
    """With an orbit hold, where the first homotopy (without the hold) ends and
    the second (IPOPT, with the hold, from that solution) starts; also where
    a warm-started homotopy starts (:func:`solve`). The hold is hard to meet
    from the initial guess, easy from the solution without it."""
    ipopt_expand: bool = True
    """Expand IPOPT's NLP to SX before solving, as FATROP's is: its
    evaluations then cost next to nothing (as MX graphs they were 40-45 % of
    a warm iteration), and the longer build is paid once by the solver cache
    (``python benchmarks/ocp.py --compare-expand``)."""
    monotone_down_to_sigma: float = 1e-4
    """A warm-started IPOPT stage with sigma at or above this keeps the barrier
    parameter monotone from :data:`WARM_MU_INIT`; the smaller sigmas let
    IPOPT adapt it from :data:`WARM_ADAPTIVE_MU_INIT`. At the larger sigmas
    the adaptive rule can raise the barrier far from a warm point; at the
    smaller ones it is the faster. A first stage from a simulated guess (no
    multipliers) stays adaptive."""
    max_wall_time_s: float | None = None
    """The wall-clock limit per stage, of either solver: a bound on a solve
    that must not hold up the rest, such as a re-plan in a study."""
    fatrop_stall_s: float = 60.0
    """A FATROP stage that prints no new iteration for this long is stopped
    (:mod:`relev.ocp.isolated`) and, with ``hybrid``, retried with IPOPT:
    its iterations take about a second, and from some starts one never ends."""
    fatrop_dual_limit: float = 1e10
    """A FATROP stage whose dual infeasibility passes this is stopped as
    diverged, and with ``hybrid`` retried with IPOPT. On ``m22g`` the largest
    is 3e5; the 24 g case's first stage passed 1e9 at iteration 40 and went
    on to 3e18 before it stalled."""
    warm_start_push: float = 1e-6
    """IPOPT's ``warm_start_bound_push``, ``warm_start_mult_bound_push`` and
    ``warm_start_slack_bound_push`` on a warm stage: how far the previous
    stage's solution is moved inside its bounds. IPOPT's default, 1e-3,
    pushes a converged homotopy stage far from its own solution: on ``m22g``
    the warm stages took 363 iterations with it and 192 with 1e-6."""
    polish_from_sigma: float | None = 1e-2
    """After the first converged stage at or below this sigma, fix each node's
    contact as that stage has it and solve once without the relaxation
    (:mod:`relev.ocp.polish`); if that converges and is complementary, it
    ends the homotopy, else the homotopy goes on. ``None``: the homotopy runs
    to ``sigma_end``. On ``m22g`` it replaced six stages (106 iterations)
    by 31 iterations, at an objective 3 % lower."""
    polish_max_iter: int = 80
    """The closing solve's iteration cap (or ``max_iter``, if smaller): where it fails, it fails slowly
    (from the 22 g stage at sigma = 0.1, whose contact read is wrong, it had
    not converged after 117 iterations), and the homotopy then goes on."""
    cache_dir: Path | None = field(default_factory=default_cache_dir)
    """Where built solvers are kept and found again (:mod:`relev.ocp.solver_cache`); ``None``: no cache."""

    def sigmas(self) -> list[float]:
        """The stages' relaxation bounds, ``sigma_start`` down to ``sigma_end``
        (one stage when they are equal)."""
        n = max(0, math.ceil(math.log(self.sigma_end / self.sigma_start) / math.log(self.sigma_factor) - 1e-9))
        out = [self.sigma_start * self.sigma_factor**k for k in range(n + 1)]
        out[-1] = min(out[-1], self.sigma_end) if out[-1] > self.sigma_end else out[-1]
        return out


def options_for(case: Any, progress: bool = True) -> SolverOptions:
    """The solver settings a case file gives.

    Parameters
    ----------
    case
        A :class:`relev.ocp.case.Case`.
    progress
        Log a line per stage.
    """
    return SolverOptions(
        case.sigma_start,
        case.sigma_end,
        case.sigma_factor,
        case.ipopt_tol,
        case.max_iter_per_stage,
        progress=progress,
        solver=case.solver,
    )


@dataclass
class Stage:
    """One homotopy stage: its relaxation bound, outcome, cost and residuals."""

    sigma: float
    status: str
    success: bool
    iterations: int
    time_s: float
    objective: float
    complementarity_residual_N: float
    complementarity_residual_m: float
    solver: str = ""
    """The solver that finished the stage (with its failed attempts counted in time and iterations)."""
    orbit_hold: bool = False
    """A stage after the first homotopy, with the orbit hold in place."""
    integral_current: bool = False
    """A stage with the integral-current rows in place (:attr:`relev.ocp.problem.RecoveryNlp.integral_rows`)."""
    evaluation_time_s: float = 0.0
    """Of ``time_s``, the time spent evaluating the NLP's functions and
    derivatives (the rest is mostly the solver's linear algebra)."""
    worst_violations: list[dict[str, Any]] = field(default_factory=list)
    """For a failed stage, the constraint groups violated where it ended,
    worst first (:meth:`relev.ocp.problem.RecoveryNlp.violations`)."""
    barrier: str = ""
    """How IPOPT moved its barrier parameter in the stage: ``monotone`` or ``adaptive`` (FATROP: its own)."""
    active_set_fixed: bool = False
    """The homotopy's closing solve, with each node's contact fixed
    (:mod:`relev.ocp.polish`); its ``sigma`` is 0."""

    @property
    def evaluation_share(self) -> float:
        """``evaluation_time_s`` as a fraction of ``time_s`` (0 for a stage that took no time)."""
        return self.evaluation_time_s / self.time_s if self.time_s > 0 else 0.0


@dataclass
class OcpSolution:
    """The stages run and the last iterate: scaled ``z``, and unscaled states
    ``x``, contact forces ``lam_n`` (N) and controls ``u`` at ``times_s``."""

    stages: list[Stage]
    z: np.ndarray
    x: np.ndarray
    lam_n: np.ndarray
    u: np.ndarray
    times_s: np.ndarray
    build_time_s: float
    solve_time_s: float
    n_variables: int
    n_constraints: int
    gap_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    solver_builds: list[dict[str, Any]] = field(default_factory=list)
    lam_g: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lam_x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The last stage's constraint and bound multipliers (empty if no stage returned any)."""
    """Per solver built: ``{"solver", "warm", "cached", "time_s"}``, ``cached``
    when it was loaded from the cache (:mod:`relev.ocp.solver_cache`)."""

    @property
    def status(self) -> str:
        return self.stages[-1].status if self.stages else "not solved"

    @property
    def complementarity_residual_N(self) -> float:
        return self.stages[-1].complementarity_residual_N if self.stages else math.inf

    @property
    def complementarity_residual_m(self) -> float:
        return self.stages[-1].complementarity_residual_m if self.stages else math.inf

    @property
    def success(self) -> bool:
        """Converged at every stage and complementary within 1 N / 10 nm at the end."""
        return (
            bool(self.stages)
            and all(s.success for s in self.stages)
            and self.complementarity_residual_N <= RESIDUAL_GOAL_N
            and self.complementarity_residual_m <= RESIDUAL_GOAL_M
        )

    @property
    def predicted_peak_contact_force_N(self) -> float:
        return float(np.max(self.lam_n)) if self.lam_n.size else 0.0

    def summary(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "success": self.success,
            "stages": [s.__dict__ for s in self.stages],
            "iterations_per_stage": [s.iterations for s in self.stages],
            "iterations_total": sum(s.iterations for s in self.stages),
            "build_time_s": self.build_time_s,
            "solver_builds": self.solver_builds,
            "solve_time_s": self.solve_time_s,
            "n_variables": self.n_variables,
            "n_constraints": self.n_constraints,
            "complementarity_residual_N": self.complementarity_residual_N,
            "complementarity_residual_m": self.complementarity_residual_m,
            "predicted_peak_contact_force_N": self.predicted_peak_contact_force_N,
        }


def complementarity_residuals(lam_n: np.ndarray, gap_m: np.ndarray) -> tuple[float, float]:
    """``max min(lambda, gap)`` in N and in m: every node needs lambda <= 1 N or gap <= 10 nm.

    The two numbers are the worst node measured each way: the force where the
    gap is open by more than the gap goal, and the gap where the force exceeds
    the force goal.
    """
    lam = np.maximum(lam_n, 0.0)
    gap = np.maximum(gap_m, 0.0)
    r_n = float(np.max(np.minimum(lam, gap / RESIDUAL_GOAL_M * RESIDUAL_GOAL_N), initial=0.0))
    r_m = float(np.max(np.minimum(gap, lam / RESIDUAL_GOAL_N * RESIDUAL_GOAL_M), initial=0.0))
    return r_n, r_m


def _kind(opts: SolverOptions, sigma: float) -> str:
    if opts.solver == "hybrid":
        return "fatrop" if sigma >= opts.fatrop_down_to_sigma * (1 - 1e-9) else "ipopt"
    return opts.solver


def _monotone(opts: SolverOptions, sigma: float, warm: bool) -> bool:
    return warm and sigma >= opts.monotone_down_to_sigma * (1 - 1e-9)


def _barrier(opts: SolverOptions, kind: str, sigma: float, warm: bool) -> str:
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


def _stopped_words(status: str, iterations: int, opts: SolverOptions) -> str:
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


def _make_solver(
    nlp: RecoveryNlp, opts: SolverOptions, kind: str, warm: bool, monotone: bool = False
) -> tuple[ca.Function, bool]:
    """A FATROP (stage-structured Riccati) or IPOPT (MUMPS) solver of the NLP;
    ``monotone`` for a warm IPOPT stage with a monotone barrier parameter.
    Also whether it came from the cache."""
    if kind == "fatrop":
        st = nlp.structure
        fopts: dict[str, Any] = {"print_level": _print_level(opts, kind), "tol": opts.tol, "max_iter": opts.max_iter}
        if warm:
            fopts["mu_init"] = WARM_MU_INIT
        return _nlpsol(
            nlp,
            opts,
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
        "expand": opts.ipopt_expand,
    }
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
    if warm and monotone:
        ipopt.update({"ipopt.mu_strategy": "monotone", "ipopt.mu_init": WARM_MU_INIT})
    return _nlpsol(nlp, opts, "ipopt", ipopt)


def _nlpsol(nlp: RecoveryNlp, opts: SolverOptions, plugin: str, options: dict[str, Any]) -> tuple[ca.Function, bool]:
    """The solver, from the cache when it was built before; says which on stderr."""
    t = time.perf_counter()
    solver, hit = cached_nlpsol("recovery", plugin, nlp.nlp, options, opts.cache_dir)
    if opts.progress and opts.cache_dir is not None:
        how = "loaded from the cache" if hit else "built and cached"
        log(f"ocp: {plugin} solver {how} in {time.perf_counter() - t:.1f} s")
    return solver, hit


def solve(nlp: RecoveryNlp, z0: np.ndarray, opts: SolverOptions, warm_start: bool = False) -> OcpSolution:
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
        Scaled start point (:meth:`relev.ocp.problem.RecoveryNlp.scaled_guess`).
    opts
        Solver and homotopy settings.
    warm_start
        ``z0`` is near a solution (a solved trajectory's simulation): one
        IPOPT homotopy from ``hold_sigma_start`` with every condition in place.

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
        return _solve(nlp, z0, opts, warm_start)


def _solve(nlp: RecoveryNlp, z0: np.ndarray, opts: SolverOptions, warm_start: bool) -> OcpSolution:
    held_opts = replace(opts, solver="ipopt", sigma_start=opts.hold_sigma_start)
    if warm_start:
        return _homotopy(nlp, z0, held_opts, held=nlp.holds)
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


def _homotopy(nlp: RecoveryNlp, z0: np.ndarray, opts: SolverOptions, held: bool = False) -> OcpSolution:
    sigmas = opts.sigmas()
    label = "ocp held stage" if held else "ocp stage"
    solvers: dict[tuple[str, bool, bool, int], ca.Function] = {}
    builds: list[dict[str, Any]] = []

    def solver_for(kind: str, warm: bool, monotone: bool = False, max_iter: int | None = None) -> ca.Function:
        key = (kind, warm, monotone, opts.max_iter if max_iter is None else max_iter)
        if key not in solvers:
            t = time.perf_counter()
            solvers[key], hit = _make_solver(nlp, replace(opts, max_iter=key[3]), kind, warm, monotone)
            builds.append({"solver": kind, "warm": warm, "cached": hit, "time_s": time.perf_counter() - t})
        return solvers[key]

    with ticking("ocp: building the solver", enabled=opts.progress):
        solver_for(_kind(opts, sigmas[0]), False)
    build = builds[0]["time_s"]
    n_var = int(nlp.nlp["x"].numel())
    n_con = int(nlp.nlp["g"].numel())
    if opts.progress:
        log(f"ocp: {n_var} variables, {n_con} constraints, built in {build:.1f} s; homotopy {len(sigmas)} stages")
    z = np.asarray(z0, dtype=float).copy()
    lam_g: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    stages: list[Stage] = []
    solve_time = 0.0
    ubg = nlp.ubg.copy()
    for k, sigma in enumerate(sigmas):
        ubg[nlp.comp_rows] = sigma
        kinds = [_kind(opts, sigma)]
        if kinds[0] == "fatrop" and opts.solver == "hybrid":
            kinds.append("ipopt")
        bounds = (nlp.lbx, nlp.ubx, nlp.lbg, ubg)
        run = _attempt(kinds, (z, lam_g, lam_x), bounds, sigma, solver_for, f"{label} {k + 1}", opts)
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
            fixed = fixed_contact_bounds(nlp, z)
            polish_opts = replace(opts, max_iter=min(opts.polish_max_iter, opts.max_iter))
            run = _attempt(["ipopt"], (z, lam_g, lam_x), fixed, sigma, solver_for, f"{label} {k + 1} polish", polish_opts)
            solve_time += run.time_s
            polished = _stage(nlp, run.point()[0], run, 0.0, held) if run.res is not None else None
            polished_ok = polished is not None and polished.success and _complementary(polished)
            if opts.progress:
                words = "converged" if polished_ok else f"did not close the homotopy ({run.status})"
                log(f"{label} {k + 1}: contact fixed at each node, {words} in {run.iterations} it, {run.time_s:.1f} s")
            if polished_ok:
                polished.active_set_fixed = True
                z, lam_g, lam_x = run.point()
                stages.append(polished)
                _log_stage(f"{label} {k + 1} polish", polished, z, nlp, opts)
                break
    x, lam_n, u = nlp.unscale(z)
    times = nlp.times_s
    build = sum(b["time_s"] for b in builds)
    multipliers = [np.zeros(0) if m is None else m for m in (lam_g, lam_x)]
    return OcpSolution(stages, z, x, lam_n, u, times, build, solve_time, n_var, n_con, nlp.gaps(x, lam_n), builds, *multipliers)


@dataclass
class _Run:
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

    def point(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return tuple(np.asarray(self.res[key]).ravel() for key in ("x", "lam_g", "lam_x"))  # type: ignore[index]


def _attempt(
    kinds: list[str],
    start: tuple[np.ndarray, np.ndarray | None, np.ndarray | None],
    bounds: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    sigma: float,
    solver_for: Any,
    label: str,
    opts: SolverOptions,
) -> _Run:
    """Solve from ``start`` (``z``, multipliers or ``None``) within ``bounds``
    (``lbx, ubx, lbg, ubg``) with each of ``kinds`` in turn until one converges."""
    z, lam_g, lam_x = start
    lbx, ubx, lbg, ubg = bounds
    total, iters, evals = 0.0, 0, 0.0
    for kind in kinds:
        args: dict[str, Any] = {"x0": z, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        if lam_g is not None:
            args["lam_g0"] = lam_g
            args["lam_x0"] = lam_x
        warm = lam_g is not None
        barrier = _barrier(opts, kind, sigma, warm)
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
        evals += sum(float(v) for key, v in st.items() if key.startswith("t_wall_nlp_"))
        status = str(st["return_status"])
        ok = bool(st.get("success")) or status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        if ok or kind == kinds[-1]:
            break
        if opts.progress:
            log(f"{label}: {kind} {_stopped_words(status, n_it, opts)} after {n_it} iterations, {dt:.1f} s; retrying with IPOPT")
    return _Run(res, status, ok, kind, barrier, iters, total, evals)


def _stage(nlp: RecoveryNlp, z: np.ndarray, run: _Run, sigma: float, held: bool) -> Stage:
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
    )


def _log_stage(label: str, stage: Stage, z: np.ndarray, nlp: RecoveryNlp, opts: SolverOptions) -> None:
    if not opts.progress:
        return
    peak = float(np.max(nlp.unscale(z)[1]))
    log(
        f"{label}: sigma={stage.sigma:.0e} {' '.join(filter(None, (stage.solver, stage.barrier)))} "
        f"{'converged' if stage.success else _stopped_words(stage.status, stage.iterations, opts)} "
        f"in {stage.iterations} it, {stage.time_s:.1f} s; "
        f"peak {peak:.0f} N; complementarity {stage.complementarity_residual_N:.2g} N / "
        f"{stage.complementarity_residual_m:.2g} m"
    )


def _complementary(stage: Stage) -> bool:
    return stage.complementarity_residual_N <= RESIDUAL_GOAL_N and stage.complementarity_residual_m <= RESIDUAL_GOAL_M


def _polishes(opts: SolverOptions, sigma: float, k: int, sigmas: list[float]) -> bool:
    """Whether the homotopy tries to close with the contact fixed after the stage ``k`` at ``sigma``."""
    return (
        opts.polish_from_sigma is not None
        and opts.solver != "fatrop"
        and sigma <= opts.polish_from_sigma * (1 + 1e-9)
        and k < len(sigmas) - 1
    )


__all__ = ["DISP_SCALE_M", "FORCE_SCALE_N", "OcpSolution", "SolverOptions", "solve"]
