"""Running a scenario in the high-fidelity simulator; figure in the paper's layout.

Examples
--------
>>> from relev.analysis.scenario import load_scenario
>>> sc = load_scenario("fig5")
>>> sorted(paper_layout_panels(sc))[:2]
['a', 'b']
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from relev.analysis.ensemble import EnsembleOptions, EnsembleResult, perturbed, run_members
from relev.analysis.scenario import Scenario, agrees, classify, load_scenario, outcome_label, rub_windows
from relev.model.output import package_version, save_figure
from relev.model.rig import Rig
from relev.model.rotor import Rotor
from relev.model.simulation.assembly import build_sim_model, load_models
from relev.model.simulation.inputs import InputSource
from relev.model.simulation.result import SimResult
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.simulation.state import SimState, initial_state
from relev.model.trajectory import InputTrajectory


@dataclass
class ScenarioRun:
    scenario: Scenario
    result: SimResult
    rig: Rig

    @property
    def run_up(self) -> bool:
        return len(set(self.scenario.speed.speeds_rad_s)) > 1

    @property
    def outcome(self) -> str:
        """What the run shows and where (:func:`relev.analysis.scenario.outcome_label`)."""
        return outcome_label(self.result.summary(self.scenario.windows), self.result.channels, self.run_up)

    def summary(self) -> dict[str, Any]:
        s = self.result.summary(self.scenario.windows)
        run_up = self.run_up
        observed = classify(s, self.result.channels, run_up)
        paper = self.scenario.paper_outcome
        ch = self.result.channels
        extra: dict[str, Any] = {
            "full_rub_windows_s": {name: rub_windows(ch, name) for name in s["tdb"]},
        }
        if run_up:
            sp = self.scenario.speed
            first = [v["first_contact_s"] for v in s["tdb"].values() if v["first_contact_s"] is not None]
            last = [v["last_contact_s"] for v in s["tdb"].values() if v["last_contact_s"] is not None]
            extra["contact_speed_band_rad_s"] = (
                [float(sp.speed(np.array([min(first)]))[0]), float(sp.speed(np.array([max(last)]))[0])] if first else None
            )
        if self.result.partial:
            observed = f"partial run: {self.result.message}"
        return {
            "scenario": self.scenario.name,
            "description": self.scenario.description,
            "paper_figure": self.scenario.paper_figure,
            "paper_outcome": paper,
            "observed_outcome": observed,
            "agrees_with_paper": agrees(paper, observed),
            "outcome": outcome_label(s, ch, run_up),
            "paper_values": self.scenario.paper_values,
            **extra,
            **s,
        }

    def plot(self, path_stem: str | Path, pdf: bool = False) -> list[Path]:
        return plot_scenario(self, path_stem, pdf)


def paper_layout_panels(sc: Scenario) -> dict[str, str]:
    """Panel letters as in the paper: Figure 3 starts with speed, Figures 4-7 with the disturbance."""
    first = "speed" if not sc.disturbances else "disturbance"
    return {"a": first, "b": "displacement A", "c": "contact force A", "d": "displacement B", "e": "contact force B"}


def plot_scenario(run: ScenarioRun, path_stem: str | Path, pdf: bool = False) -> list[Path]:
    import matplotlib.pyplot as plt

    r, sc = run.result, run.scenario
    ch = r.channels
    t = ch["time_s"]
    fig, ax = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    ax[0, 0].plot(t, ch["speed_rad_s"], "k")
    ax[0, 0].set_ylabel("speed (rad/s)")
    ax[0, 0].set_title("(a) rotor speed" if not sc.disturbances else "speed", fontsize=9)
    ax[0, 1].plot(t, ch["disturbance_N"], "k")
    ax[0, 1].set_ylabel("disturbance (N)")
    ax[0, 1].set_title("(a) disturbance force on " + (sc.disturbances[0].station if sc.disturbances else "-"), fontsize=9)
    c_t = run.rig.tdb.clearance_m * 1e3
    for col, name, letters in ((0, "A", "bc"), (1, "B", "de")):
        a = ax[1, col]
        a.plot(t, ch[f"tdb_{name}_rotor_radius_m"] * 1e3, lw=0.6, label="rotor")
        a.plot(t, ch[f"tdb_{name}_bearing_radius_m"] * 1e3, lw=0.8, label="TDB")
        a.axhline(c_t, color="k", ls="--", lw=0.6, label="clearance")
        a.set_ylabel("radial displacement (mm)")
        a.set_title(f"({letters[0]}) radial displacement at TDB-{name}", fontsize=9)
        a.legend(fontsize=7, loc="upper left")
        f = ax[2, col]
        f.plot(t, ch[f"tdb_{name}_contact_force_N"] / 1e3, lw=0.6, color="tab:red")
        f.set_ylabel("contact force (kN)")
        f.set_title(f"({letters[1]}) contact force at TDB-{name}", fontsize=9)
        f.set_xlabel("time (s)")
    for a in ax.ravel():
        for te, _ in sc.strategy_events():
            a.axvline(te, color="0.5", lw=0.5, ls=":")
        a.grid(True, alpha=0.3)
    for te, label in sc.strategy_events():
        ax[0, 1].annotate(label, (te, ax[0, 1].get_ylim()[1]), fontsize=6, rotation=90, va="top")
    s = run.summary()
    fig.suptitle(
        f"{sc.name}: {sc.description}\npaper: {s['paper_outcome']}; relev: {s['observed_outcome']}"
        + (" (PARTIAL RUN)" if r.partial else ""),
        fontsize=9,
    )
    fig.tight_layout()
    return save_figure(fig, path_stem, pdf)


def run_scenario(
    sc: Scenario,
    rig: Rig,
    rotor: Rotor,
    options: SimOptions | None = None,
    extra_inputs: list[InputSource] | None = None,
    metadata: dict[str, Any] | None = None,
    state: SimState | None = None,
) -> ScenarioRun:
    """The scenario from its contact-free orbit (or from ``state``)."""
    sm = build_sim_model(rig, rotor)
    meta = {"rig_hash": rig.hash, "scenario": sc.name, "relev_version": package_version(), "model": "full FE"}
    if rotor.n_dof != getattr(rotor, "full", rotor).n_dof:
        meta["model"] = f"reduced ({rotor.n_dof} coordinates)"
    meta.update(metadata or {})
    res = simulate(sm, sc.setup(rotor, rig, extra_inputs), options, state=state, metadata=meta)
    return ScenarioRun(sc, res, rig)


@dataclass(frozen=True)
class ScenarioMember:
    """One perturbed run of a scenario, from plain arguments (it runs in a worker process)."""

    scenario_path: str
    rig_path: str | None
    options: SimOptions
    ensemble: EnsembleOptions
    inputs_path: str | None = None
    allow_other_rig: bool = False

    def __call__(self, member: int) -> str:
        rig, rotor, sm = load_models(self.rig_path)
        sc = load_scenario(self.scenario_path, rig)
        extra = [InputTrajectory.read(self.inputs_path, rig, self.allow_other_rig).to_table()] if self.inputs_path else []
        setup = sc.setup(rotor, rig, extra)
        state = perturbed(initial_state(sm, setup), member, self.ensemble)
        res = simulate(sm, setup, replace(self.options, progress=False), state=state)
        return ScenarioRun(sc, res, rig).outcome


def scenario_ensemble(
    nominal: ScenarioRun,
    rig_path: str | None,
    options: SimOptions,
    ensemble: EnsembleOptions,
    inputs_path: str | None = None,
    allow_other_rig: bool = False,
) -> EnsembleResult:
    """The other members of ``nominal``'s ensemble (``nominal`` is member 0)."""
    member = ScenarioMember(nominal.scenario.path, rig_path, options, ensemble, inputs_path, allow_other_rig)
    return run_members(member, nominal.outcome, ensemble, nominal.scenario.name, options.progress)


def downsample(channels: dict[str, np.ndarray], every: int) -> dict[str, np.ndarray]:
    return {k: v[::every] for k, v in channels.items()}
