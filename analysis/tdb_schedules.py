"""TDB-only recovery schedules beyond the paper's, swept from one rub state.

The schedules (:mod:`relev.analysis.tdb_schedule`: the follow and stroke
families) are run in the high-fidelity simulator from the same state.
A schedule *recovers* when the run, continued ``settle_s`` after its inputs
end, is contact-free at its end (:attr:`relev.model.simulation.result.SimResult.contact_free_at_end`).
:func:`stroke_scan` repeats the follow family with the stroke changed, to
find the stroke a rub needs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from relev.analysis.tdb_schedule import ScheduleStart, TdbSchedule, rub_phases
from relev.model.output import save_figure
from relev.model.progress import Progress
from relev.model.rig import Rig
from relev.model.simulation.assembly import SimModel, build_sim_model
from relev.model.simulation.inputs import SimSetup, SpeedProfile
from relev.model.simulation.result import RECOVERED_WINDOW_S, SimResult
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.simulation.state import SimState
from relev.model.trajectory import InputTrajectory
from relev.model.unbalance import Unbalance


@dataclass
class ScheduleOutcome:
    """How one schedule's run ended: the TDB stroke (m), contact-free at the
    end or not, the last contact (s after the start), the peak contact force
    (N) and the simulator's status."""

    schedule: TdbSchedule
    stroke_m: float
    contact_free_at_end: bool
    last_contact_s: float | None
    """Last contact after the start (s after it; None if there was none)."""
    peak_contact_force_N: float
    final_mean_contact_force_N: float
    """Mean of the summed TDB contact forces over the last
    :data:`~relev.model.simulation.result.RECOVERED_WINDOW_S` of the run."""
    status: str

    def row(self) -> dict[str, Any]:
        return {
            **dataclasses.asdict(self.schedule),
            "label": self.schedule.label,
            "stroke_m": self.stroke_m,
            "contact_free_at_end": self.contact_free_at_end,
            "last_contact_s": self.last_contact_s,
            "peak_contact_force_N": self.peak_contact_force_N,
            "final_mean_contact_force_N": self.final_mean_contact_force_N,
            "status": self.status,
        }


def outcome_of(run: SimResult, schedule: TdbSchedule, stroke_m: float, t0_s: float) -> ScheduleOutcome:
    t = run.time_s
    final = t >= t[-1] - RECOVERED_WINDOW_S
    force = sum(run.channels[f"tdb_{n}_contact_force_N"] for n in run.tdb_names)
    last = [s.get("last_contact_s") for s in run.contact_stats.values()]
    last = [x - t0_s for x in last if x is not None and x >= t0_s]
    return ScheduleOutcome(
        schedule,
        stroke_m,
        bool(run.contact_free_at_end),
        max(last) if last else None,
        run.peak_contact_force_N,
        float(np.mean(force[final])),
        run.status,
    )


@dataclass
class ScheduleStudy:
    """The outcomes of TDB-only schedules from one state.

    Attributes
    ----------
    outcomes : list of ScheduleOutcome
        One per schedule run (and stroke, m).
    speed_rad_s : float
        The running speed (rad/s).
    start_s : float
        Simulation time of the state the schedules start from (s).
    phases_rad : dict
        The rotor's phase at each TDB relative to ``speed_rad_s * t`` (rad).
    """

    outcomes: list[ScheduleOutcome]
    speed_rad_s: float
    start_s: float
    phases_rad: dict[str, float]

    @property
    def recovered(self) -> list[ScheduleOutcome]:
        """The outcomes contact-free at the end of their run."""
        return [o for o in self.outcomes if o.contact_free_at_end]

    def fastest_recovery(self, kind: str = "stroke") -> ScheduleOutcome | None:
        """The recovered ``kind`` schedule whose last contact comes first (then
        the one with the shortest inputs, then the lowest peak), if any."""
        ok = [o for o in self.recovered if o.schedule.kind == kind]
        return min(
            ok,
            key=lambda o: (o.last_contact_s or 0.0, o.schedule.input_revolutions, o.peak_contact_force_N),
            default=None,
        )

    def trajectory(self, outcome: ScheduleOutcome, sm: SimModel, metadata: dict[str, Any]) -> InputTrajectory:
        """A stroke schedule's inputs as an input trajectory whose time origin is
        the study's start (zero AMB currents), with ``metadata`` added."""
        if outcome.schedule.kind != "stroke":
            raise ValueError(f"{outcome.schedule.label}: only a stroke schedule is open-loop")
        start = ScheduleStart(self.speed_rad_s, self.start_s, self.phases_rad, outcome.stroke_m, sm.axis_tdb, sm.tdb_names)
        _, (table,) = outcome.schedule.inputs(start)
        meta = {
            "time_origin_s": self.start_s,
            "inputs": "tdb",
            "solver_status": f"not an OCP: the TDB schedule '{outcome.schedule.label}'",
        }
        n = len(table.times_s)
        return InputTrajectory(table.times_s, np.zeros((n, sm.n_axes)), table.tdb, {**meta, **metadata})

    def summary(self) -> dict[str, Any]:
        by: dict[tuple, dict[str, Any]] = {}
        for o in self.outcomes:
            key = (o.schedule.kind, o.schedule.tdbs, o.stroke_m)
            d = by.setdefault(key, {"kind": key[0], "tdbs": list(key[1]), "stroke_m": key[2], "schedules": 0, "recovered": 0})
            d["schedules"] += 1
            d["recovered"] += int(o.contact_free_at_end)
        best = min(self.recovered, key=lambda o: o.peak_contact_force_N, default=None)
        return {
            "speed_rad_s": self.speed_rad_s,
            "start_s": self.start_s,
            "rotor_phase_at_tdb_rad": self.phases_rad,
            "schedules": len(self.outcomes),
            "recovered": len(self.recovered),
            "by_family": list(by.values()),
            "lowest_peak_recovered": None if best is None else best.row(),
            "fastest_stroke_recovery": None if (f := self.fastest_recovery()) is None else f.row(),
            "outcomes": [o.row() for o in self.outcomes],
        }

    def plot(self, path_stem: str | Path, pdf: bool = False) -> list[Path]:
        """Final contact force per schedule: follow against its length, stroke
        against its phase offset (one line per hold and ramp); one column per
        TDB set, one row per family and stroke. A recovered schedule sits at
        0 N, ringed."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        sets = list(dict.fromkeys(o.schedule.tdbs for o in self.outcomes))
        panels = list(dict.fromkeys((o.schedule.kind, o.stroke_m) for o in self.outcomes))
        top = 1.1 * max((o.final_mean_contact_force_N for o in self.outcomes), default=1.0) + 1.0
        fig, axes = plt.subplots(len(panels), len(sets), figsize=(5.5 * len(sets), 3.0 * len(panels)), squeeze=False)
        for (kind, stroke), ax_row in zip(panels, axes):
            for who, ax in zip(sets, ax_row):
                sel = [o for o in self.outcomes if (o.schedule.kind, o.stroke_m, o.schedule.tdbs) == (kind, stroke, who)]
                if not sel:
                    ax.set_visible(False)
                    continue
                groups: dict[str, list[ScheduleOutcome]] = {}
                for o in sel:
                    sch = o.schedule
                    key = "" if kind == "follow" else f"hold {sch.hold_revolutions:g}, ramp {sch.ramp_revolutions:g} rev"
                    groups.setdefault(key, []).append(o)
                for name, g in groups.items():
                    x = [o.schedule.hold_revolutions if kind == "follow" else o.schedule.phase_offset_deg for o in g]
                    order = np.argsort(x)
                    xs = np.asarray(x)[order]
                    ax.plot(xs, [g[i].final_mean_contact_force_N for i in order], ".-", label=name or None)
                    ax.plot(
                        xs[[g[i].contact_free_at_end for i in order]],
                        np.zeros(sum(o.contact_free_at_end for o in g)),
                        "o",
                        mfc="none",
                        mec="k",
                        ms=8,
                    )
                if kind == "follow":
                    ax.set_xscale("log")
                    ax.set_xlabel("follow length (revolutions)")
                else:
                    ax.set_xlabel("phase offset from the rotor (deg)")
                    ax.legend(fontsize=6)
                ax.set_ylim(-0.04 * top, top)
                ax.set_ylabel("final mean contact force (N)")
                ax.set_title(f"{kind} {'+'.join(who)}, stroke {stroke * 1e3:g} mm", fontsize=9)
                ax.grid(True, alpha=0.3)
        fig.suptitle(
            f"TDB-only schedules from t = {self.start_s:.3f} s at {self.speed_rad_s:g} rad/s (ringed: contact-free at the end)",
            fontsize=10,
        )
        fig.tight_layout()
        return save_figure(fig, path_stem, pdf)


def run_schedules(
    sm: SimModel,
    state: SimState,
    unbalance: Unbalance,
    speed_rad_s: float,
    schedules: list[TdbSchedule],
    settle_s: float = RECOVERED_WINDOW_S,
    progress: bool = True,
    label: str = "TDB schedules",
    phases_rad: dict[str, float] | None = None,
) -> ScheduleStudy:
    """Each schedule from ``state``, its run continued ``settle_s`` after its
    inputs end; ``phases_rad`` if known, else :func:`rub_phases` of ``state``.

    Parameters
    ----------
    sm, state
        The simulator model (its TDB stroke, m) and the state to start from.
    unbalance, speed_rad_s
        The unbalance and the constant speed (rad/s).
    schedules
        The schedules, e.g. :func:`schedule_family`.
    settle_s
        Run after the inputs end (s); a schedule recovers when the run is
        contact-free over its last :data:`~relev.model.simulation.result.RECOVERED_WINDOW_S`.
    progress, label
        A progress line per schedule on stderr, headed ``label``.
    phases_rad
        The rotor's phase at each TDB (rad), if known.

    Returns
    -------
    ScheduleStudy
    """
    phases = rub_phases(sm, state, unbalance, speed_rad_s) if phases_rad is None else phases_rad
    start = ScheduleStart(speed_rad_s, float(state.t_s), phases, sm.rig.tdb.stroke_radial_m, sm.axis_tdb, sm.tdb_names)
    bar = Progress(label, len(schedules), "schedules", progress)
    outcomes = []
    for i, s in enumerate(schedules):
        follow, inputs = s.inputs(start)
        setup = SimSetup(
            s.input_revolutions * start.revolution_s + settle_s,
            SpeedProfile.constant(speed_rad_s),
            unbalance,
            True,
            follow=follow,
            inputs=inputs,
        )
        run = simulate(sm, setup, SimOptions(progress=False), state=state)
        outcomes.append(outcome_of(run, s, start.stroke_m, start.t0_s))
        bar.update(i + 1, s.label)
    bar.close()
    return ScheduleStudy(outcomes, speed_rad_s, start.t0_s, phases)


def stroke_scan(
    rig: Rig,
    sm: SimModel,
    state: SimState,
    unbalance: Unbalance,
    speed_rad_s: float,
    strokes_m: list[float],
    schedules: list[TdbSchedule],
    settle_s: float = RECOVERED_WINDOW_S,
    progress: bool = True,
    base: ScheduleStudy | None = None,
) -> ScheduleStudy:
    """``schedules`` (follow ones: a stroke schedule uses the whole stroke by
    definition) with the rig's TDB stroke set to each of ``strokes_m``; the
    state, and so the rub, is the same for all. ``base``, a study from the
    same state on the rig as it is (``sm``), gives its phases and its
    outcomes at the rig's stroke, which are then not run again."""
    phases = base.phases_rad if base is not None else rub_phases(sm, state, unbalance, speed_rad_s)
    known = {} if base is None else {o.schedule: o for o in base.outcomes}
    outcomes: list[ScheduleOutcome] = []
    for stroke in strokes_m:
        if stroke == rig.tdb.stroke_radial_m and all(s in known for s in schedules):
            outcomes += [known[s] for s in schedules]
            continue
        rig_s = dataclasses.replace(rig, tdb=dataclasses.replace(rig.tdb, stroke_radial_m=stroke))
        sm_s = sm if stroke == rig.tdb.stroke_radial_m else build_sim_model(rig_s, sm.rotor)
        label = f"stroke {stroke * 1e3:g} mm"
        outcomes += run_schedules(sm_s, state, unbalance, speed_rad_s, schedules, settle_s, progress, label, phases).outcomes
    return ScheduleStudy(outcomes, speed_rad_s, float(state.t_s), phases)
