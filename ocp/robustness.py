"""Robustness of an exported optimal trajectory under seeded perturbations.

Each sample perturbs what the OCP took as known:

* the unbalance magnitude (x U(0.8, 1.2)) and phase (+ U(-30, 30) deg) per disk;
* the start of the trajectory within one revolution (U(0, T_rev));
* the TDB friction coefficient (U(0.1, 0.2)).

The rotor is brought into rub with the perturbed unbalance and friction
(the case's disturbance), then the trajectory — computed for the nominal
case — is replayed open-loop, and the paper's strategies are run from the
same state with the same delay. A sample whose rotor is contact-free before
any strategy starts is counted apart (``no-rub``) and left out of the rates.
Success is no contact over the final :data:`SUCCESS_WINDOW_S` of the run
(for the optimal trajectory: the 0.5 s after its inputs end).

Sample ``k`` is drawn from ``numpy.random.default_rng([seed, k])``, so a
sample does not depend on how many are drawn or where they run.

Examples
--------
>>> lo, hi = wilson_interval(180, 200)
>>> round(lo, 3), round(hi, 3)
(0.851, 0.934)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from analysis.strategies import PAPER_STRATEGIES, paper_strategy
from model.output import save_figure
from model.progress import Progress
from model.rig import load_rig
from model.simulation.assembly import load_models
from model.simulation.inputs import SimSetup, SpeedProfile, TimeTable
from model.simulation.result import FINAL_WINDOW_S, SimResult
from model.simulation.runner import SimOptions, simulate
from model.trajectory import InputTrajectory
from model.unbalance import Unbalance
from ocp.case import load_case
from ocp.setup import case_disturbance

MASS_RANGE = (0.8, 1.2)
PHASE_RANGE_DEG = 30.0
MU_RANGE = (0.1, 0.2)
SUCCESS_WINDOW_S = 0.5
PAPER_RUN_S = 1.0
Z95 = 1.959963984540054

Mapper = Callable[[Callable[..., Any], Iterable[Any], Any], Iterator[tuple[int, Any]]]


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


@dataclass(frozen=True)
class Perturbation:
    index: int
    mass_factors: tuple[float, ...]
    phase_offsets_deg: tuple[float, ...]
    start_shift_s: float
    friction_coefficient: float

    @classmethod
    def draw(cls, seed: int, index: int, n_disks: int, revolution_s: float) -> Perturbation:
        rng = np.random.default_rng([seed, index])
        return cls(
            index,
            tuple(float(x) for x in rng.uniform(*MASS_RANGE, n_disks)),
            tuple(float(x) for x in rng.uniform(-PHASE_RANGE_DEG, PHASE_RANGE_DEG, n_disks)),
            float(rng.uniform(0.0, revolution_s)),
            float(rng.uniform(*MU_RANGE)),
        )


@dataclass(frozen=True)
class Job:
    """What a worker needs: files, not objects, so it runs anywhere."""

    case_path: str
    rig_path: str | None
    trajectory_path: str
    step_s: float


def _success(res: SimResult) -> bool:
    t1 = float(res.time_s[-1])
    return (not res.partial) and res.contact_free_between(t1 - SUCCESS_WINDOW_S, t1)


def run_sample(p: Perturbation, job: Job) -> dict[str, Any]:
    """One perturbed sample: rub, then the optimal trajectory and each paper strategy."""
    rig, rotor, sm_nominal = load_models(job.rig_path)
    rig_mu = dataclasses.replace(rig, tdb=dataclasses.replace(rig.tdb, friction_coefficient=p.friction_coefficient))
    sm = dataclasses.replace(sm_nominal, rig=rig_mu)
    case = load_case(job.case_path, rig)
    ub = Unbalance.on_disks(
        rig,
        {d: case.unbalance_mass_kg * f for d, f in zip(case.disks, p.mass_factors)},
        dict(zip(case.disks, p.phase_offsets_deg)),
    )
    speed = SpeedProfile.constant(case.speed_rad_s)
    opt = SimOptions(step_s=job.step_s, energy_audit=False, progress=False)
    t0 = case.ocp_start_s
    row: dict[str, Any] = {**dataclasses.asdict(p), "rub": False, "message": ""}
    rub = simulate(sm, SimSetup(t0, speed, ub, True, [case_disturbance(case)]), opt)
    if rub.partial:
        row["message"] = rub.message
        return row
    if rub.contact_free_between(t0 - FINAL_WINDOW_S, t0):
        return row
    row["rub"] = True
    first = rub.most_loaded_tdb(t0 - FINAL_WINDOW_S, t0)
    row["rub_tdb"] = first
    tr = InputTrajectory.read(job.trajectory_path, rig).to_table()
    start = t0 + p.start_shift_s
    shifted = TimeTable(tr.times_s, tr.amb, tr.tdb, tr.offset_s + p.start_shift_s)
    dur = p.start_shift_s + case.horizon_s + SUCCESS_WINDOW_S
    r = simulate(sm, SimSetup(dur, speed, ub, True, inputs=[shifted]), opt, rub.final_state)
    row["optimal_success"] = _success(r)
    row["optimal_peak_N"] = r.peak_contact_force_N
    for name in PAPER_STRATEGIES:
        follow, inputs = paper_strategy(name, rotor, rig, ub, case.speed_rad_s, start, first)
        setup = SimSetup(p.start_shift_s + PAPER_RUN_S, speed, ub, True, follow=follow, inputs=inputs)
        r = simulate(sm, setup, opt, rub.final_state)
        row[f"{name}_success"] = _success(r)
        row[f"{name}_peak_N"] = r.peak_contact_force_N
    return row


@dataclass
class Robustness:
    case: str
    seed: int
    rows: list[dict[str, Any]]

    @property
    def strategies(self) -> list[str]:
        return ["optimal", *PAPER_STRATEGIES]

    def rates(self) -> dict[str, dict[str, Any]]:
        rub = [r for r in self.rows if r["rub"]]
        out = {}
        for s in self.strategies:
            k = sum(bool(r[f"{s}_success"]) for r in rub)
            lo, hi = wilson_interval(k, len(rub))
            peaks = [r[f"{s}_peak_N"] for r in rub]
            out[s] = {
                "successes": k,
                "samples_in_rub": len(rub),
                "success_rate": k / len(rub) if rub else math.nan,
                "ci95": [lo, hi],
                "median_peak_contact_force_N": float(np.median(peaks)) if peaks else math.nan,
            }
        return out

    def summary(self) -> dict[str, Any]:
        return {
            "case": self.case,
            "seed": self.seed,
            "samples": len(self.rows),
            "samples_without_rub": sum(not r["rub"] and not r["message"] for r in self.rows),
            "samples_failed_before_strategies": [r["message"] for r in self.rows if r["message"]],
            "perturbations": {
                "mass_factor": MASS_RANGE,
                "phase_deg": [-PHASE_RANGE_DEG, PHASE_RANGE_DEG],
                "start_shift": "U(0, one revolution)",
                "friction_coefficient": MU_RANGE,
            },
            "success_window_s": SUCCESS_WINDOW_S,
            "strategies": self.rates(),
        }

    def plot(self, path_stem: str | Path, pdf: bool = False) -> list[Path]:
        import matplotlib.pyplot as plt

        rates = self.rates()
        fig, ax = plt.subplots(figsize=(6, 3.5))
        names = list(rates)
        x = np.arange(len(names))
        r = np.array([rates[n]["success_rate"] for n in names])
        lo = np.array([rates[n]["ci95"][0] for n in names])
        hi = np.array([rates[n]["ci95"][1] for n in names])
        ax.bar(x, 100 * r, color=["#31a354", "#9ecae1", "#6baed6", "#3182bd"])
        ax.errorbar(x, 100 * r, yerr=[100 * (r - lo), 100 * (hi - r)], fmt="none", ecolor="k", capsize=4)
        ax.axhline(90, color="k", ls=":", lw=0.8)
        ax.set_xticks(x, [n.replace("_", "\n") for n in names], fontsize=7)
        ax.set_ylabel("success rate (%), 95 % Wilson CI")
        n = rates[names[0]]["samples_in_rub"]
        ax.set_title(f"case {self.case}: {n} perturbed samples in rub (seed {self.seed})", fontsize=9)
        ax.set_ylim(0, 105)
        fig.tight_layout()
        return save_figure(fig, path_stem, pdf)


def robustness(job: Job, samples: int, seed: int, mapper: Mapper, progress: bool = True) -> Robustness:
    """Run ``samples`` perturbed samples through ``mapper`` (e.g. Dask)."""
    rig = load_rig(job.rig_path)
    case = load_case(job.case_path, rig)
    draws = [Perturbation.draw(seed, k, len(case.disks), case.revolution_s) for k in range(samples)]
    rows: list[dict[str, Any] | None] = [None] * samples
    prog = Progress(f"robustness {case.name}", samples, "samples", progress)
    failed = 0
    for done, (k, row) in enumerate(mapper(run_sample, draws, job), start=1):
        rows[k] = row
        failed += bool(row["message"])
        prog.update(done, f"{done} done, {failed} failed")
    prog.close()
    return Robustness(case.name, seed, [r for r in rows if r is not None])
