"""The reduced rotor against the full one in a nonlinear run with contact.

:mod:`relev.analysis.reduction_check` compares frequencies and unbalance responses,
which a few modes and static corrections get right. A TDB impact is another
matter: the contact lasts tens of microseconds, and its force depends on
how the shaft near the TDB responds at those time scales. This module runs
one simulator setup from one full-model state on the FE rotor and on the
rotor reduced at each of several cutoffs (the simulator's own AMB, contact
and TDB models in every run), and lists each run's contact episodes, so
that the cutoff a recovery OCP needs can be read from it.

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> from relev.model.simulation.inputs import Disturbance, SimSetup, SpeedProfile
>>> from relev.model.simulation.runner import SimOptions, simulate
>>> from relev.model.unbalance import Unbalance
>>> rig, rotor, sm = load_models()
>>> ub = Unbalance.on_disks(rig, {"disk2": 2e-3})
>>> start = simulate(sm, SimSetup(0.01, SpeedProfile.constant(900.0), ub, True), SimOptions(progress=False))
>>> setup = SimSetup(0.005, SpeedProfile.constant(900.0), ub, True)
>>> study = replay_on_reductions(rig, rotor, sm, start.final_state, setup, [3000.0])
>>> study.summary()["reduced"][0]["rotor_dof"]
16
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from relev.model.output import save_figure
from relev.model.progress import log
from relev.model.reduction import bearing_stations, reduce_rotor
from relev.model.rig import Rig
from relev.model.rotor import RotorModel
from relev.model.simulation.assembly import SimModel, build_sim_model
from relev.model.simulation.inputs import SimSetup
from relev.model.simulation.reduced import reduced_state
from relev.model.simulation.result import SimResult
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.simulation.state import SimState


@dataclass(frozen=True)
class ContactEpisode:
    """One uninterrupted contact at a TDB, times from the run's start."""

    start_s: float
    end_s: float
    peak_n: float
    ongoing_at_start: bool


def contact_episodes(run: SimResult, tdb: str, t0_s: float) -> list[ContactEpisode]:
    """The contact episodes of ``run`` at ``tdb`` from its recorded samples
    (record every step to catch an impact of a few steps)."""
    t = run.time_s - t0_s
    f = run.channels[f"tdb_{tdb}_contact_force_N"]
    on = np.concatenate([[False], f > 0.0, [False]])
    starts = np.flatnonzero(~on[:-1] & on[1:])
    ends = np.flatnonzero(on[:-1] & ~on[1:])
    return [ContactEpisode(float(t[a]), float(t[b - 1]), float(f[a:b].max()), bool(a == 0)) for a, b in zip(starts, ends)]


def first_impact(episodes: list[ContactEpisode]) -> ContactEpisode | None:
    """The first contact that begins during the run (not one under way at its start)."""
    return next((e for e in episodes if not e.ongoing_at_start), None)


@dataclass
class ReductionReplay:
    """The runs of :func:`replay_on_reductions` and their contact episodes."""

    t0_s: float
    tdb_names: list[str]
    full_dof: int
    full: SimResult
    cutoffs_rad_s: list[float]
    rotor_dof: list[int]
    reduced: list[SimResult]

    def _per_tdb(self, run: SimResult) -> dict[str, dict[str, Any]]:
        out = {}
        for n in self.tdb_names:
            eps = contact_episodes(run, n, self.t0_s)
            imp = first_impact(eps)
            out[n] = {
                "peak_contact_force_N": float(run.contact_stats[n]["peak_contact_force_N"]),
                "episodes": len(eps),
                "first_impact_start_s": imp.start_s if imp else None,
                "first_impact_peak_N": imp.peak_n if imp else None,
            }
        return out

    def summary(self) -> dict[str, Any]:
        """Per run (``full``, then ``reduced`` by cutoff): status, rotor size
        and, per TDB (``tdbs``), the peak force, the number of contact
        episodes and the first impact; for the reduced runs also their ratios
        to the full run's."""
        full = self._per_tdb(self.full)
        reduced = []
        for cut, dof, run in zip(self.cutoffs_rad_s, self.rotor_dof, self.reduced):
            tdbs = self._per_tdb(run)
            for n, v in tdbs.items():
                a, b = full[n]["first_impact_peak_N"], v["first_impact_peak_N"]
                v["first_impact_peak_vs_full"] = b / a if (a and b is not None) else None
                p = full[n]["peak_contact_force_N"]
                v["peak_vs_full"] = v["peak_contact_force_N"] / p if p else None
            reduced.append({"cutoff_rad_s": cut, "rotor_dof": dof, "status": run.status, "tdbs": tdbs})
        return {"full": {"rotor_dof": self.full_dof, "status": self.full.status, "tdbs": full}, "reduced": reduced}

    def plot(self, path_stem: str | Path, pdf: bool = False, window_s: float | None = None) -> list[Path]:
        """Contact force at each TDB, the full rotor against each reduction."""
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(len(self.tdb_names), 1, figsize=(9, 3 * len(self.tdb_names)), sharex=True, squeeze=False)
        runs = [(f"{cut:g} rad/s ({dof} dof)", run) for cut, dof, run in zip(self.cutoffs_rad_s, self.rotor_dof, self.reduced)]
        for ax, n in zip(axes[:, 0], self.tdb_names):
            for label, run in runs:
                ax.plot((run.time_s - self.t0_s) * 1e3, run.channels[f"tdb_{n}_contact_force_N"] / 1e3, lw=0.8, label=label)
            f = self.full.channels[f"tdb_{n}_contact_force_N"]
            ax.plot(
                (self.full.time_s - self.t0_s) * 1e3, f / 1e3, "k", lw=1.2, zorder=5, label=f"full FE rotor ({self.full_dof} dof)"
            )
            ax.set_ylabel(f"TDB-{n} contact force (kN)")
            ax.grid(True, alpha=0.3)
        if window_s is None:
            # up to the last contact of any run: the rest is contact-free
            last = [
                e.end_s for run in [self.full, *self.reduced] for n in self.tdb_names for e in contact_episodes(run, n, self.t0_s)
            ]
            window_s = 1.1 * max(last, default=float(self.full.time_s[-1] - self.t0_s)) + 1e-3
        axes[0, 0].set_xlim(0.0, window_s * 1e3)
        axes[-1, 0].set_xlabel("time after the start (ms)")
        axes[0, 0].legend(fontsize=7, title="rotor", title_fontsize=7)
        fig.suptitle(
            "the same run on the full rotor and on reduced rotors (modes below the cutoff + static corrections)", fontsize=9
        )
        fig.tight_layout()
        return save_figure(fig, path_stem, pdf)


def replay_on_reductions(
    rig: Rig,
    rotor: RotorModel,
    sm: SimModel,
    state: SimState,
    setup: SimSetup,
    cutoffs_rad_s: list[float],
    progress: bool = False,
) -> ReductionReplay:
    """Run ``setup`` from the full-model ``state`` on ``sm`` and on the rotor
    reduced at each cutoff, with the OCP's static corrections (at the AMB and
    TDB stations); every step recorded."""
    opt = SimOptions(progress=False, record_every=1)
    if progress:
        log(f"reduction replay: full FE rotor ({rotor.n_dof} dof)")
    full = simulate(sm, setup, opt, state)
    runs, dofs = [], []
    for cut in cutoffs_rad_s:
        red = reduce_rotor(rotor, rig, cut, stations=bearing_stations(rig))
        if progress:
            log(f"reduction replay: cutoff {cut:g} rad/s ({red.n_dof} dof)")
        runs.append(simulate(build_sim_model(rig, red), setup, opt, reduced_state(state, red)))
        dofs.append(red.n_dof)
    return ReductionReplay(float(state.t_s), sm.tdb_names, sm.n_rotor, full, list(cutoffs_rad_s), dofs, runs)


__all__ = ["ContactEpisode", "ReductionReplay", "contact_episodes", "first_impact", "replay_on_reductions"]
