"""Settings of the recovery NLP's solvers and homotopy (:class:`SolverOptions`).

A case file gives the homotopy's range and the iteration cap
(:func:`options_for`); the rest are the choices ``docs/solver.md`` explains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from relev.ocp.solver_cache import default_cache_dir

RESIDUAL_GOAL_N = 1.0
RESIDUAL_GOAL_M = 10e-9
"""A converged solution is complementary within 1 N or 10 nm at every node."""
WARM_MU_INIT = 1e-6
"""FATROP's barrier parameter on a warm start, and IPOPT's on a monotone warm stage."""
WARM_ADAPTIVE_MU_INIT = 1e-4
"""IPOPT's initial barrier parameter on an adaptive warm stage."""
INERTIA_FREE_TOL = 1e-12
"""IPOPT's ``neg_curv_test_tol`` with :attr:`SolverOptions.inertia_free`: the
curvature a step must show along itself to be taken without the inertia test."""


IPOPT_DERIVATIVES = ("stagewise", "expand", "mx")


@dataclass(frozen=True)
class SolverOptions:
    """FATROP, IPOPT and homotopy settings (from the case file when built by :func:`options_for`)."""

    sigma_start: float = 1.0
    sigma_end: float = 1e-8
    sigma_factor: float = 0.1
    tol: float = 1e-6
    max_iter: int = 300
    linear_solver: str = "mumps"
    mumps_pivot_order: int = 5
    """MUMPS's fill-reducing ordering: 5 is METIS, the fastest on this NLP
    (``python benchmarks/ocp.py --compare-linear`` compares them). The MUMPS
    in CasADi's wheel has neither PORD (4) nor SCOTCH (3); it replaces
    either with METIS."""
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
    ipopt_derivatives: str = "stagewise"
    """How IPOPT gets the NLP's derivatives. ``stagewise``: each kind of
    node's Jacobian and Hessian block differentiated once in SX and mapped
    over its nodes (:mod:`relev.ocp.nlp_derivatives`); built in about a
    second, evaluated as fast as the expanded NLP. ``expand``: the whole NLP
    expanded to SX and differentiated by CasADi (25-60 s a solver on ``m22g``).
    ``mx``: CasADi's derivatives of the MX graph (40-45 % of a warm iteration
    in their evaluation). The three give the same iterates to rounding
    (``python benchmarks/ocp.py --compare-expand``)."""
    monotone_down_to_sigma: float = 1e-4
    """A warm-started IPOPT stage with sigma at or above this keeps the barrier
    parameter monotone from :data:`WARM_MU_INIT`; the smaller sigmas let
    IPOPT adapt it from :data:`WARM_ADAPTIVE_MU_INIT`. At the larger sigmas
    the adaptive rule can raise the barrier far from a warm point; at the
    smaller ones it is the faster. A stage from a guess (no multipliers)
    follows :attr:`cold_monotone`."""
    cold_monotone: bool = True
    """An IPOPT stage started from the tool's own guess (no multipliers: the
    first stage, or one that FATROP gave up) keeps the barrier parameter
    monotone from IPOPT's 0.1 instead of adapting it. The first stage of a
    held homotopy (from the first one's solution, or a warm start's from a
    solved trajectory: :func:`relev.ocp.solver.solve`) stays adaptive. On the 22 g first stage the adaptive
    rule's iterations depend on the last digits of the derivatives (103
    stagewise, 274 expanded to SX); the monotone one took 115, 111 and 104
    with stagewise, expanded and MX derivatives."""
    max_wall_time_s: float | None = None
    """The wall-clock limit per stage, of either solver: a bound on a solve
    that must not hold up the rest, such as a re-plan in a study."""
    fatrop_stall_s: float = 20.0
    """A FATROP stage that prints no new iteration for this long is stopped
    (:mod:`relev.ocp.isolated`) and, with ``hybrid``, retried with IPOPT:
    its iterations take 0.25-0.8 s, and from some starts one never ends (on
    ``m22g`` the first stage's 91st, in its restoration phase)."""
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
    inertia_free: bool = False
    """IPOPT accepts a step whose KKT matrix has the wrong inertia when the
    step is a descent direction for the barrier problem
    (``neg_curv_test_tol``, Chiang and Zavala's inertia-free test), instead
    of adding ``delta_w I`` to the Hessian and factorising again until the
    inertia is right."""
    keep_solvers: bool = False
    """Keep the built solvers in the process for later solves of the same
    NLP (:func:`relev.ocp.solver_cache.cached_nlpsol`): a re-planner's
    (:mod:`relev.ocp.replan`), whose NLPs differ in their bounds only."""
    cache_dir: Path | None = field(default_factory=default_cache_dir)
    """Where built solvers are kept and found again (:mod:`relev.ocp.solver_cache`); ``None``: no cache."""

    def __post_init__(self) -> None:
        if self.ipopt_derivatives not in IPOPT_DERIVATIVES:
            raise ValueError(f"ipopt_derivatives must be one of {IPOPT_DERIVATIVES}, not {self.ipopt_derivatives!r}")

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
