"""Small ensembles: does an outcome survive perturbations at the level of rounding?

Where a rub or a failure mode is a symmetry breaking, which way it goes can
be decided by the last bits of a sum: the step size, the BLAS threads or a
library's version. An ensemble runs the same set-up several times, each
member from the nominal initial state multiplied by ``1 + eps * n`` (``n``
standard normal per coordinate, ``eps`` = :attr:`EnsembleOptions.relative_perturbation`,
member 0 unperturbed), and reports each outcome's share. A set-up whose
members disagree is *fragile*: its nominal outcome is one draw, not a
result.

Examples
--------
>>> e = EnsembleResult(["full rub at TDB-A"] * 15 + ["full rub at TDB-B"], EnsembleOptions())
>>> e.fragile, e.majority, e.shares["full rub at TDB-A"]
(True, 'full rub at TDB-A', 0.9375)
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from relev.model.progress import Progress
from relev.model.simulation.state import SimState

RUNS = 16
RELATIVE_PERTURBATION = 1e-12


@dataclass(frozen=True)
class EnsembleOptions:
    """How an ensemble is drawn.

    Attributes
    ----------
    runs
        Members, the nominal run included.
    relative_perturbation
        ``eps``: each coordinate of the initial displacements and velocities
        is multiplied by ``1 + eps * n``. 1e-12 is a few thousand units in the
        last place: far below any physical tolerance, above the differences
        that threading or a library version make.
    seed
        Seeds member ``k``'s draw as ``numpy.random.default_rng([seed, k])``.
    workers
        Processes (default: one per core).
    """

    runs: int = RUNS
    relative_perturbation: float = RELATIVE_PERTURBATION
    seed: int = 0
    workers: int | None = None

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ValueError(f"an ensemble needs at least one run, got {self.runs}")
        if not 0.0 <= self.relative_perturbation < 1e-3:
            raise ValueError(f"relative_perturbation must lie in [0, 1e-3), got {self.relative_perturbation}")


def perturbed(state: SimState, member: int, options: EnsembleOptions) -> SimState:
    """``state`` for ensemble member ``member`` (member 0: a copy of ``state``)."""
    out = state.copy()
    if member == 0 or options.relative_perturbation == 0.0:
        return out
    rng = np.random.default_rng([options.seed, member])
    eps = options.relative_perturbation
    out.q = out.q * (1.0 + eps * rng.standard_normal(out.q.shape))
    out.v = out.v * (1.0 + eps * rng.standard_normal(out.v.shape))
    return out


@dataclass
class EnsembleResult:
    """The outcome of each member, member 0 (the nominal run) first."""

    outcomes: list[str]
    options: EnsembleOptions

    @property
    def shares(self) -> dict[str, float]:
        """Each outcome's share of the members, most frequent first."""
        n = len(self.outcomes)
        return {k: v / n for k, v in Counter(self.outcomes).most_common()}

    @property
    def fragile(self) -> bool:
        """The members disagree."""
        return len(set(self.outcomes)) > 1

    @property
    def majority(self) -> str:
        return next(iter(self.shares))

    def to_dict(self) -> dict[str, Any]:
        return {
            "runs": len(self.outcomes),
            "relative_perturbation": self.options.relative_perturbation,
            "seed": self.options.seed,
            "shares": self.shares,
            "fragile": self.fragile,
            "nominal_outcome": self.outcomes[0],
            "majority_outcome": self.majority,
        }

    def text(self) -> str:
        shares = ", ".join(f"{k} {v:.0%}" for k, v in self.shares.items())
        flag = "FRAGILE" if self.fragile else "robust"
        return f"ensemble of {len(self.outcomes)} (eps {self.options.relative_perturbation:g}): {flag}: {shares}"


def run_members(
    member: Callable[[int], str], nominal: str, options: EnsembleOptions, label: str, progress: bool = True
) -> EnsembleResult:
    """Members 1..runs-1 of ``member`` (a picklable callable: member index -> outcome) on worker processes.

    ``nominal`` is member 0's outcome, computed by the caller (who keeps its
    full record). The callable runs in other processes, so it must do its
    own loading from plain arguments; an exception in it is carried back
    as the error it raised.
    """
    rest = list(range(1, options.runs))
    outcomes = [nominal]
    if not rest:
        return EnsembleResult(outcomes, options)
    workers = max(1, min((os.cpu_count() or 1) if options.workers is None else options.workers, len(rest)))
    bar = Progress(f"{label} ensemble", len(rest), "runs", enabled=progress)
    if workers == 1:
        for k in rest:
            outcomes.append(member(k))
            bar.update(len(outcomes) - 1)
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for out in pool.map(member, rest):
                outcomes.append(out)
                bar.update(len(outcomes) - 1)
    bar.close()
    return EnsembleResult(outcomes, options)
