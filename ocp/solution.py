"""What a recovery NLP's homotopy returns: its stages and the solution, and the complementarity residuals they report.

:func:`relev.ocp.solver.solve` runs the homotopy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from relev.ocp.solver_options import RESIDUAL_GOAL_M, RESIDUAL_GOAL_N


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
    """A stage with the integral-current rows in place (:attr:`relev.ocp.nlp.RecoveryNlp.integral_rows`)."""
    evaluation_time_s: float = 0.0
    """Of ``time_s``, the time spent evaluating the NLP's functions and
    derivatives (the rest is mostly the solver's linear algebra)."""
    worst_violations: list[dict[str, Any]] = field(default_factory=list)
    """For a failed stage, the constraint groups violated where it ended,
    worst first (:meth:`relev.ocp.nlp.RecoveryNlp.violations`)."""
    barrier: str = ""
    """How IPOPT moved its barrier parameter in the stage: ``monotone`` or ``adaptive`` (FATROP: its own)."""
    active_set_fixed: bool = False
    """The homotopy's closing solve, with each node's contact fixed
    (:mod:`relev.ocp.polish`); its ``sigma`` is 0."""
    regularised_iterations: int = 0
    """Iterations whose KKT matrix the solver regularised (the ``lg(rg)``
    column of its table; counted where the table is read, with progress on).
    Each costs one or more factorisations more than an iteration without."""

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
    """Per solver built: ``{"solver", "warm", "cached", "source", "time_s"}``, ``cached``
    when it was loaded from the cache or kept from an earlier solve (``source``: ``"disk"``, ``"kept"``
    or ``"built"``; :mod:`relev.ocp.solver_cache`)."""
    lam_g: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    """The multipliers of the constraints and of the variable bounds at ``z``
    (``None`` if no stage returned): a re-plan's warm start (:mod:`relev.ocp.replan`)."""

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
        return bool(self.stages) and all(s.success for s in self.stages) and complementary(self.stages[-1])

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


def complementary(stage: Stage) -> bool:
    """Whether ``stage`` ended complementary within the goals (1 N, 10 nm)."""
    return stage.complementarity_residual_N <= RESIDUAL_GOAL_N and stage.complementarity_residual_m <= RESIDUAL_GOAL_M
