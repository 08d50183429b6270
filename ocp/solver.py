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
from typing import Any

import casadi as ca
import numpy as np

from relev.model.progress import log, ticking
from relev.ocp.interrupts import check as check_interrupt
from relev.ocp.interrupts import interrupt_guard
from relev.ocp.problem import DISP_SCALE_M, FORCE_SCALE_N, RecoveryNlp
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
    ipopt_expand: bool = False
    """Expand IPOPT's NLP to SX before solving: cheaper function evaluations,
    a build about ten times as long (``python benchmarks/ocp.py
    --compare-expand``). Off by default: the homotopy's path is sensitive to
    the rounding that expansion changes."""
    monotone_down_to_sigma: float = 1e-4
    """A warm-started IPOPT stage with sigma at or above this keeps the barrier
    parameter monotone from :data:`WARM_MU_INIT`; the smaller sigmas let
    IPOPT adapt it from :data:`WARM_ADAPTIVE_MU_INIT`. At the larger sigmas
    the adaptive rule can raise the barrier far from a warm point; at the
    smaller ones it is the faster. A first stage from a simulated guess (no
    multipliers) stays adaptive."""
    max_wall_time_s: float | None = None
    """IPOPT's wall-clock limit per stage (FATROP has none): a bound on a
    solve that must not hold up the rest, such as a re-plan in a study."""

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


def _watched(opts: SolverOptions) -> bool:
    """Whether a stage's iteration table is read for progress (the solvers' own output is off)."""
    return opts.progress and opts.print_level == 0


def _print_level(opts: SolverOptions) -> int:
    return SOLVER_PRINT_LEVEL if _watched(opts) else opts.print_level


def _stopped_words(status: str, iterations: int, opts: SolverOptions) -> str:
    """A stage's end in words: a cap reached is said so."""
    if iterations >= opts.max_iter or "Maximum_Iterations" in status:
        return f"reached its iteration cap of {opts.max_iter} ({status})"
    if "Wall_Time" in status:
        return f"reached its wall-time cap ({status})"
    return status


def _make_solver(nlp: RecoveryNlp, opts: SolverOptions, kind: str, warm: bool, monotone: bool = False) -> ca.Function:
    """A FATROP (stage-structured Riccati) or IPOPT (MUMPS) solver of the NLP;
    ``monotone`` for a warm IPOPT stage with a monotone barrier parameter."""
    if kind == "fatrop":
        st = nlp.structure
        fopts: dict[str, Any] = {"print_level": _print_level(opts), "tol": opts.tol, "max_iter": opts.max_iter}
        if warm:
            fopts["mu_init"] = WARM_MU_INIT
        return ca.nlpsol(
            "recovery",
            "fatrop",
            nlp.nlp,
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
        # not expanded by default: see SolverOptions.ipopt_expand
        "expand": opts.ipopt_expand,
    }
    if opts.max_wall_time_s is not None:
        ipopt["ipopt.max_wall_time"] = float(opts.max_wall_time_s)
    if warm:
        ipopt.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": WARM_ADAPTIVE_MU_INIT})
    if warm and monotone:
        ipopt.update({"ipopt.mu_strategy": "monotone", "ipopt.mu_init": WARM_MU_INIT})
    return ca.nlpsol("recovery", "ipopt", nlp.nlp, ipopt)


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
            solve_time_s=sol.solve_time_s + part.solve_time_s,
        )
    return sol


def _homotopy(nlp: RecoveryNlp, z0: np.ndarray, opts: SolverOptions, held: bool = False) -> OcpSolution:
    sigmas = opts.sigmas()
    label = "ocp held stage" if held else "ocp stage"
    solvers: dict[tuple[str, bool, bool], ca.Function] = {}
    build = 0.0

    def solver_for(kind: str, warm: bool, monotone: bool = False) -> ca.Function:
        nonlocal build
        key = (kind, warm, monotone)
        if key not in solvers:
            t = time.perf_counter()
            solvers[key] = _make_solver(nlp, opts, *key)
            build += time.perf_counter() - t
        return solvers[key]

    with ticking("ocp: building the solver", enabled=opts.progress):
        solver_for(_kind(opts, sigmas[0]), False)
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
        stage_time, stage_iters, stage_eval, barrier = 0.0, 0, 0.0, ""
        for kind in kinds:
            args: dict[str, Any] = {"x0": z, "lbx": nlp.lbx, "ubx": nlp.ubx, "lbg": nlp.lbg, "ubg": ubg}
            if lam_g is not None:
                args["lam_g0"] = lam_g
                args["lam_x0"] = lam_x
            warm = lam_g is not None
            barrier = _barrier(opts, kind, sigma, warm)
            solver = solver_for(kind, warm, barrier == "monotone")
            ts = time.perf_counter()
            with IterationWatch(f"{label} {k + 1} ({kind})", opts.progress_every_s, _watched(opts)):
                res = solver(**args)
            # a stage stopped by Ctrl-C returns like a failed one: stop the run, not the stage
            check_interrupt()
            dt = time.perf_counter() - ts
            solve_time += dt
            stage_time += dt
            st = solver.stats()
            stage_iters += int(st["iter_count"])
            stage_eval += sum(float(v) for key, v in st.items() if key.startswith("t_wall_nlp_"))
            status = str(st["return_status"])
            ok = bool(st.get("success")) or status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
            if ok or kind == kinds[-1]:
                break
            if opts.progress:
                words = _stopped_words(status, int(st["iter_count"]), opts)
                log(f"{label} {k + 1}: {kind} {words} after {st['iter_count']} iterations, {dt:.1f} s; retrying with IPOPT")
        z = np.asarray(res["x"]).ravel()
        lam_g = np.asarray(res["lam_g"]).ravel()
        lam_x = np.asarray(res["lam_x"]).ravel()
        x, lam_n, u = nlp.unscale(z)
        gaps = _gaps(nlp, x, lam_n)
        r_n, r_m = complementarity_residuals(lam_n, gaps)
        stages.append(
            Stage(
                sigma=sigma,
                status=status,
                success=ok,
                iterations=stage_iters,
                time_s=stage_time,
                objective=float(res["f"]),
                complementarity_residual_N=r_n,
                complementarity_residual_m=r_m,
                solver=kind,
                barrier=barrier,
                orbit_hold=held,
                integral_current=bool(nlp.integral_rows.size),
                evaluation_time_s=stage_eval,
            )
        )
        if opts.progress:
            log(
                f"{label} {k + 1}: sigma={sigma:.0e} {' '.join(filter(None, (kind, barrier)))} "
                f"{'converged' if ok else _stopped_words(status, stage_iters, opts)} "
                f"in {stage_iters} it, {stage_time:.1f} s; "
                f"peak {lam_n.max():.0f} N; complementarity {r_n:.2g} N / {r_m:.2g} m"
            )
        if not ok:
            worst = nlp.violations(z, sigma)[:WORST_REPORTED]
            stages[-1].worst_violations = [{"constraints": g, "violation": v, "node_time_s": t} for g, v, t in worst]
            if opts.progress:
                log(f"{label} {k + 1}: where it stopped: " + "; ".join(f"{g} {v:.3g} at {t * 1e3:.2f} ms" for g, v, t in worst))
            break
    x, lam_n, u = nlp.unscale(z)
    times = nlp.times_s
    return OcpSolution(stages, z, x, lam_n, u, times, build, solve_time, n_var, n_con, _gaps(nlp, x, lam_n))


def _gaps(nlp: RecoveryNlp, x: np.ndarray, lam_n: np.ndarray) -> np.ndarray:
    y = nlp.model.output_map @ x
    return np.array([np.asarray(nlp.gap_fn(y[:, k], lam_n[:, k])).ravel() for k in range(x.shape[1])]).T


__all__ = ["DISP_SCALE_M", "FORCE_SCALE_N", "OcpSolution", "SolverOptions", "solve"]
