"""Robustness of the recovery strategies under seeded perturbations.

Each sample perturbs what the OCP and the strategies took as known:

* the unbalance magnitude (x U(0.8, 1.2)) and phase (+ U(-30, 30) deg) per disk;
* the start of the trajectory within one revolution (U(0, T_rev));
* the TDB friction coefficient (U(0.1, 0.2));
* the AMB force coefficient (x U(0.95, 1.05));
* the TDB support stiffness (x U(0.7, 1.3));

and the sampled strategies read their sensors with
:data:`SENSOR_NOISE_M` rms of noise.

The rotor is brought into rub with the perturbed plant (the case's
disturbance). The strategy is asked for at ``t0 + start shift``. The
case's optimal trajectory (when the job has one) is played three ways:

``optimal``
    the trajectory computed for the nominal case, open-loop, from the
    request on;
``optimal_keyphasor``
    the same trajectory, held back to the next instant in phase with the
    one it was computed for (a keyphasor trigger, at most one revolution);
``optimal_replanned``
    the closed-loop element: at the keyphasor instant the plant state is
    measured and the case's OCP is solved again from it, on the planner's
    nominal model (nominal unbalance and friction: the planner does not
    know the perturbation), by :class:`relev.ocp.replan.Replanner`: on
    the nominal plan's NLP, one solve from the nominal solution and
    multipliers with its contact sequence fixed, then, if that does not
    converge, the case's cold homotopy on the same NLP. Full-state
    measurement is assumed, and the solve is taken as instantaneous (its
    time is recorded: this measures what re-planning could achieve). It
    runs on the first ``Job.replan_samples`` samples only; a solve that
    does not converge counts as a failure.

``release_and_hold``
    :class:`relev.analysis.release_and_hold.ReleaseAndHold` at 20 kHz on
    the noisy sensors, its synchronous currents from the probes' orbit over
    the 0.15 s before the blow, on the nominal model. It must stop within
    :data:`STRATEGY_MAX_S` of the request; success is then no contact in
    the 0.5 s after it stops.

The paper's strategies run from the same state with the same request time.
A sample whose rotor is contact-free before any strategy starts is counted
apart (``no-rub``) and left out of the rates. Success is no contact over the
final :data:`~relev.model.simulation.result.RECOVERED_WINDOW_S` of the run
(for an optimal trajectory: the 0.5 s after its inputs end).

Each sample in rub also records the contact-free orbit its plant and
unbalance would return to (:mod:`relev.ocp.free_orbit`), and the summary
gives every strategy's success in bands of that orbit's closeness to the
rings.

Sample ``k`` is drawn from ``numpy.random.default_rng([seed, k])``, so a
sample does not depend on how many are drawn or where they run.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from relev.analysis.release_and_hold import DESIGN_SEED, ReleaseAndHold, compensation_from_orbit, orbit_before_blow
from relev.analysis.strategies import PAPER_STRATEGIES, run_paper_strategies
from relev.model.output import save_figure, write_json
from relev.model.progress import Progress
from relev.model.rig import Rig, load_rig
from relev.model.rotor import RotorModel
from relev.model.simulation.assembly import SimModel, load_models
from relev.model.simulation.feedback import Sensors
from relev.model.simulation.inputs import SimSetup, SpeedProfile
from relev.model.simulation.result import RECOVERED_WINDOW_S, SimResult
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.trajectory import InputTrajectory
from relev.model.unbalance import Unbalance
from relev.ocp.case import Case, load_case
from relev.ocp.free_orbit import rates_by_margin, sample_margin
from relev.ocp.perturbation import (
    AMB_FORCE_RANGE,
    MASS_RANGE,
    MU_RANGE,
    PERTURBATIONS,
    PHASE_RANGE_DEG,
    SENSOR_NOISE_M,
    TDB_STIFFNESS_RANGE,
    Perturbation,
    keyphasor_start_s,
    perturbed_rub,
    play,
    success_rates,
)
from relev.ocp.robustness_replan import replanned

STRATEGY_MAX_S = 1.5
"""A sampled strategy that has not stopped this long after its request has failed."""
ORBIT_WINDOW_S = 0.15
"""How long before the blow the release-and-hold strategy records the orbit."""
PAPER_RUN_S = 1.0

Mapper = Callable[[Callable[..., Any], Iterable[Any], Any], Iterator[tuple[int, Any]]]


@dataclass(frozen=True)
class Job:
    """What a worker needs: files, not objects, so it runs anywhere."""

    case_path: str
    rig_path: str | None
    trajectory_path: str | None
    """None: no optimal trajectory, its arms are not run."""
    step_s: float
    replan_samples: int = 0
    allow_other_rig: bool = False
    """Replay a trajectory whose metadata name another rig (checked by the caller)."""
    perturbations: tuple[str, ...] = PERTURBATIONS
    """The perturbations drawn (of :data:`PERTURBATIONS`); the others stay nominal."""


def _record(row: dict[str, Any], name: str, run: SimResult) -> None:
    row[f"{name}_success"] = run.contact_free_at_end
    row[f"{name}_peak_N"] = run.peak_contact_force_N


def run_sample(p: Perturbation, job: Job) -> dict[str, Any]:
    """One perturbed sample: rub, then the optimal trajectory when the job
    has one (open-loop, keyphasor-triggered and, for the first samples,
    re-planned), the release-and-hold strategy and each paper strategy."""
    rig, rotor, sm_nominal = load_models(job.rig_path)
    p = p.only(job.perturbations, rig)
    case = load_case(job.case_path, rig)
    speed = SpeedProfile.constant(case.speed_rad_s)
    opt = SimOptions(step_s=job.step_s, energy_audit="off", progress=False)
    t0 = case.ocp_start_s
    row: dict[str, Any] = {**dataclasses.asdict(p), "rub": False, "message": ""}
    sm, ub, into = perturbed_rub(p, case, rig, rotor, opt)
    rub = into.run
    if into.stopped:
        row["message"] = rub.message
        return row
    if not into.in_rub:
        return row
    row["rub"] = True
    row.update(sample_margin(sm, ub, case.speed_rad_s))
    first = into.loaded_tdb
    row["rub_tdb"] = first
    start = t0 + p.start_shift_s
    if job.trajectory_path is not None:
        tr = InputTrajectory.read(job.trajectory_path, rig, job.allow_other_rig)
        table = tr.to_table()
        t_ref = table.offset_s
        span = float(table.times_s[-1])
        shifted = dataclasses.replace(table, offset_s=t_ref + p.start_shift_s)
        _record(row, "optimal", play(sm, speed, ub, shifted, start + span + RECOVERED_WINDOW_S, opt, rub.final_state))
        t_key = keyphasor_start_s(start, t_ref, case.revolution_s)
        keyed = dataclasses.replace(table, offset_s=t_key)
        _record(row, "optimal_keyphasor", play(sm, speed, ub, keyed, t_key + span + RECOVERED_WINDOW_S, opt, rub.final_state))
        if p.index < job.replan_samples:
            row.update(replanned(job, case, (rig, rotor, sm_nominal), sm, ub, rub, keyed, opt))
    noise_m = SENSOR_NOISE_M if "noise" in job.perturbations else 0.0
    row.update(_release_and_hold(case, rig, rotor, sm, ub, into.run, start, p.index, noise_m, opt))
    paper = run_paper_strategies(sm, rotor, ub, case.speed_rad_s, rub.final_state, start, PAPER_RUN_S, first, opt)
    for name, run in paper.items():
        _record(row, name, run)
    return row


def _release_and_hold(
    case: Case,
    rig: Rig,
    rotor: RotorModel,
    sm: SimModel,
    ub: Unbalance,
    run: SimResult,
    start_s: float,
    index: int,
    noise_m: float,
    opt: SimOptions,
) -> dict[str, Any]:
    """The release-and-hold arm: the orbit the probes record (with
    ``noise_m`` rms) before the blow, the currents the nominal model gives
    for it, the strategy from ``run``'s rub state."""
    speed = SpeedProfile.constant(case.speed_rad_s)
    blow = case.disturbance.start_s
    rng = np.random.default_rng([index, 1])
    orbit = orbit_before_blow(run, speed.angle(run.time_s), blow - ORBIT_WINDOW_S, blow, noise_m, rng)
    strategy = ReleaseAndHold(compensation_from_orbit(rotor, rig, case.speed_rad_s, orbit), start_s)
    st = run.final_state
    end = start_s + STRATEGY_MAX_S + RECOVERED_WINDOW_S
    sensors = Sensors(displacement_noise_m=noise_m, seed=index)
    res = simulate(sm, SimSetup(end - st.t_s, speed, ub, True, strategies=[strategy], sensors=sensors), opt, st)
    stop = strategy.stopped_s
    ok = stop is not None and stop <= start_s + STRATEGY_MAX_S and res.contact_free_between(stop, stop + RECOVERED_WINDOW_S)
    return {
        "release_and_hold_success": bool(ok and not res.partial),
        "release_and_hold_peak_N": res.peak_contact_force_N,
        "release_and_hold_stopped_after_s": None if stop is None else stop - start_s,
    }


@dataclass
class Robustness:
    case: str
    seed: int
    rows: list[dict[str, Any]]
    perturbed: tuple[str, ...] = PERTURBATIONS

    @property
    def strategies(self) -> list[str]:
        arms = ["optimal", "optimal_keyphasor", "optimal_replanned", "release_and_hold"]
        return [a for a in arms if any(f"{a}_success" in r for r in self.rows)] + list(PAPER_STRATEGIES)

    def rates(self, only_replanned: bool = False) -> dict[str, dict[str, Any]]:
        """Success rates over the samples in rub (with ``only_replanned``:
        over those that also ran the re-planned arm, for a paired comparison)."""
        rub = [r for r in self.rows if r["rub"] and (not only_replanned or "optimal_replanned_success" in r)]
        return success_rates(rub, self.strategies)

    def replan_summary(self) -> dict[str, Any] | None:
        rows = [r for r in self.rows if r["rub"] and "replan_converged" in r]
        if not rows:
            return None
        times = [r["replan_solve_s"] for r in rows if "replan_solve_s" in r]
        return {
            "samples": len(rows),
            "converged": sum(bool(r["replan_converged"]) for r in rows),
            "median_solve_time_s": float(np.median(times)) if times else math.nan,
            "paired_rates": self.rates(only_replanned=True),
        }

    def summary(self) -> dict[str, Any]:
        return {
            "case": self.case,
            "seed": self.seed,
            "samples": len(self.rows),
            "samples_without_rub": sum(not r["rub"] and not r["message"] for r in self.rows),
            "samples_failed_before_strategies": [r["message"] for r in self.rows if r["message"]],
            "design_seed": DESIGN_SEED,
            "perturbed": list(self.perturbed),
            "every_perturbation": set(self.perturbed) == set(PERTURBATIONS),
            "perturbations": {
                "mass_factor": MASS_RANGE,
                "phase_deg": [-PHASE_RANGE_DEG, PHASE_RANGE_DEG],
                "start_shift": "U(0, one revolution)",
                "friction_coefficient": MU_RANGE,
                "amb_force_coefficient_factor": AMB_FORCE_RANGE,
                "tdb_support_stiffness_factor": TDB_STIFFNESS_RANGE,
                "sensor_noise_m_rms": SENSOR_NOISE_M,
            },
            "success_window_s": RECOVERED_WINDOW_S,
            "strategies": self.rates(),
            "replanned": self.replan_summary(),
            "by_free_orbit_margin": rates_by_margin(self.rows, self.strategies),
        }

    def plot(self, path_stem: str | Path, pdf: bool = False) -> list[Path]:
        """Success rates with their intervals (with a re-planned arm, also on
        the samples that ran it) and the distributions of the peak contact
        force, per strategy."""
        import matplotlib.pyplot as plt

        panels = [(self.rates(), "all samples in rub")]
        if self.replan_summary() is not None:
            panels.append((self.rates(only_replanned=True), "the samples that ran the re-plan"))
        fig, axes = plt.subplots(1, len(panels) + 1, figsize=(5.5 * (len(panels) + 1), 3.8), squeeze=False)
        colours = {"optimal": "#74c476", "optimal_keyphasor": "#31a354", "optimal_replanned": "#006d2c"}
        colours |= {"release_and_hold": "#fd8d3c", **dict(zip(PAPER_STRATEGIES, ("#9ecae1", "#6baed6", "#3182bd")))}
        for ax, (rates, label) in zip(axes[0], panels):
            names = list(rates)
            x = np.arange(len(names))
            r = np.array([rates[n]["success_rate"] for n in names])
            lo = np.array([rates[n]["ci95"][0] for n in names])
            hi = np.array([rates[n]["ci95"][1] for n in names])
            ax.bar(x, 100 * r, color=[colours[n] for n in names])
            err = np.clip([100 * (r - lo), 100 * (hi - r)], 0.0, None)
            ax.errorbar(x, 100 * r, yerr=err, fmt="none", ecolor="k", capsize=4)
            ax.axhline(90, color="k", ls=":", lw=0.8)
            ax.set_xticks(x, [n.replace("_", "\n") for n in names], fontsize=7)
            ax.set_ylabel("success rate (%), 95 % Wilson CI")
            for xi, n in zip(x, (rates[k]["samples_in_rub"] for k in names)):
                ax.text(xi, 106, f"n={n}", ha="center", fontsize=6)
            ax.set_title(f"case {self.case} (seed {self.seed}): {label}", fontsize=9)
            ax.set_ylim(0, 112)
        ax = axes[0][-1]
        names = list(panels[0][0])
        rub = [row for row in self.rows if row["rub"]]
        peaks = [[row[f"{n}_peak_N"] / 1e3 for row in rub if row.get(f"{n}_peak_N") is not None] for n in names]
        box = ax.boxplot(peaks, patch_artist=True, showfliers=True, flierprops={"markersize": 2})
        for patch, n in zip(box["boxes"], names):
            patch.set_facecolor(colours[n])
        ax.set_xticks(np.arange(1, len(names) + 1), [n.replace("_", "\n") for n in names], fontsize=7)
        ax.set_ylabel("peak contact force (kN)")
        ax.set_title("peak contact force over the samples in rub", fontsize=9)
        fig.tight_layout()
        return save_figure(fig, path_stem, pdf)


def robustness(
    job: Job, samples: int, seed: int, mapper: Mapper, progress: bool = True, checkpoint: str | Path | None = None
) -> Robustness:
    """Run ``samples`` perturbed samples through ``mapper`` (e.g. Dask).

    With ``checkpoint``, every finished sample is written there at once
    (atomically), and a run started again with the same job and seed
    computes only the samples not yet stored.
    """
    rig = load_rig(job.rig_path)
    case = load_case(job.case_path, rig)
    draws = [Perturbation.draw(seed, k, len(case.unbalance.disks), case.revolution_s) for k in range(samples)]
    rows: list[dict[str, Any] | None] = [None] * samples
    # the number of re-planned samples is not in the key: a stored row serves
    # if it has the arms the job asks of it (and loses those it does not)
    traj = None if job.trajectory_path is None else Path(job.trajectory_path)
    # nor is the permission to use another rig's file: the rows depend on the file, not on it
    job_key = dataclasses.asdict(dataclasses.replace(job, replan_samples=0))
    job_key.pop("allow_other_rig")
    key = {
        "job": job_key,
        "seed": seed,
        # a trajectory solved again under the same name must not reuse old rows
        "trajectory_sha256": hashlib.sha256(traj.read_bytes()).hexdigest() if traj is not None and traj.exists() else None,
    }
    key = json.loads(json.dumps(key))  # as the checkpoint stores it (tuples become lists)
    if checkpoint is not None and Path(checkpoint).exists():
        stored = json.loads(Path(checkpoint).read_text())
        if stored.get("key") == key:
            for r in stored["rows"]:
                k = r["index"]
                replanned = "replan_converged" in r
                if k >= samples or (k < job.replan_samples and r["rub"] and not replanned):
                    continue
                rows[k] = r if k < job.replan_samples else {n: v for n, v in r.items() if "replan" not in n}
    todo = [d for d in draws if rows[d.index] is None]
    prog = Progress(f"robustness {case.name}", samples, "samples", progress)
    failed = sum(bool(r["message"]) for r in rows if r is not None)
    done = samples - len(todo)
    for k, row in mapper(run_sample, todo, job):
        rows[todo[k].index] = row
        done += 1
        failed += bool(row["message"])
        if checkpoint is not None:
            write_json(checkpoint, {"key": key, "rows": [r for r in rows if r is not None]})
        prog.update(done, f"{done} done, {failed} failed")
    prog.close()
    return Robustness(case.name, seed, [r for r in rows if r is not None], job.perturbations)
