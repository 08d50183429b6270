"""Subcommands of the time-domain work: simulate, map.

``run_*`` takes the rig file (``None``: the embedded Bath rig), the output
directory and keyword options and returns the summary; ``cmd_*`` is the
subcommand around it. ``relev results`` lives in :mod:`relev.results`.
"""

from __future__ import annotations

import argparse
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import numpy as np

from relev.analysis.coexistence import coexistence_map
from relev.analysis.ensemble import EnsembleOptions
from relev.analysis.scenario import load_scenario
from relev.analysis.scenario_run import run_scenario, scenario_ensemble
from relev.command import BadInput, CommandFailed, check_name, emit, out_dir, strictly_increasing
from relev.defaults import MAP_DURATION_S, MAP_FORCE_N, MAP_MASSES_G, MAP_OBSERVE_S, MAP_SPEEDS_RAD_S
from relev.marks import scenario_marks
from relev.model.output import write_json
from relev.model.reduction import reduce_rotor
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.inputs import Disturbance
from relev.model.simulation.options import ADAPTIVE_ENERGY_AUDIT
from relev.model.simulation.runner import SimOptions
from relev.model.trajectory import InputTrajectory, check_span

MAP_MAX_POINTS = 10_000
"""The largest ``relev map`` grid: beyond it a STEP is a typo, not a study (each point is a simulation)."""


def sim_options(
    step: float | None,
    contact_form: str,
    progress: bool,
    label: str,
    free_step: float | None = None,
    rub_step: float | None = None,
    energy_audit: str = ADAPTIVE_ENERGY_AUDIT,
) -> SimOptions:
    """The simulator options of a command.

    With no step given, :meth:`SimOptions.adaptive`, with ``free_step`` and
    ``rub_step`` (s) in place of its own where given. With ``step`` (s), that
    step throughout, but for the free and rub steps given. The samples are
    taken every whole number of free and rub steps nearest above the default
    sample interval. ``energy_audit`` is :attr:`SimOptions.energy_audit`.
    """
    fields: dict[str, Any] = {
        "contact_form": contact_form,
        "progress": progress,
        "progress_label": label,
        "energy_audit": energy_audit,
    }
    if step is None:
        given = {"free_step_s": free_step, "rub_step_s": rub_step}
        opts = SimOptions.adaptive(**{k: v for k, v in given.items() if v is not None}, **fields)
    else:
        # a step of 0 is refused by the parser
        opts = SimOptions(step_s=step, **fields).with_steps(free_step, rub_step)
    for flag, check in (("--free-step", opts.free_ratio), ("--rub-step", opts.rub_ratio)):
        try:
            check()
        except ValueError as exc:
            raise BadInput(f"{flag}: {exc}") from None
    return opts


class PartialRun(CommandFailed):
    """A simulation that stopped early; its partial results are saved (``summary``)."""

    def __init__(self, message: str, summary: dict[str, Any]) -> None:
        super().__init__(message)
        self.summary = summary


def run_simulate(
    rig: str | None,
    scenario: str | Path,
    out: str | Path,
    *,
    inputs: str | None = None,
    allow_other_rig: bool = False,
    step: float | None = None,
    free_step: float | None = None,
    rub_step: float | None = None,
    energy_audit: str = ADAPTIVE_ENERGY_AUDIT,
    contact_form: str = "standard",
    reduced: bool = False,
    ensemble: int = 1,
    progress: bool = True,
    pdf: bool = False,
) -> dict[str, Any]:
    """High-fidelity simulation of a scenario (name or file) into ``out/<scenario>/``.

    ``inputs`` (a trajectory file, of another rig only with ``allow_other_rig``)
    must act within the run. ``ensemble`` > 1 adds the runs from perturbed
    initial states (full rotor only). A run that stops early raises
    :class:`PartialRun` after writing what it has.
    """
    # every input first, then the output folder, then the work
    r = load_rig(rig)
    sc = load_scenario(scenario, r)
    extra = []
    meta: dict[str, Any] = {"contact_form": contact_form}
    if inputs:
        tr = InputTrajectory.read(inputs, r, allow_other_rig)
        check_span(tr, 0.0, sc.duration_s)
        extra.append(tr.to_table())
        meta["inputs_file"] = str(inputs)
        meta["inputs_metadata"] = tr.metadata
    opts = sim_options(step, contact_form, progress, f"simulate {sc.name}", free_step, rub_step, energy_audit)
    o = out_dir(out) / sc.name
    rotor = build_rotor(r)
    if reduced:
        rotor = reduce_rotor(rotor, r)
    run = run_scenario(sc, r, rotor, opts, extra, meta)
    o.mkdir(parents=True, exist_ok=True)
    s = run.summary()
    if ensemble > 1:
        ens = scenario_ensemble(run, rig, opts, EnsembleOptions(runs=ensemble), inputs, allow_other_rig)
        s["ensemble"] = ens.to_dict()
    s["figures"] = [str(p) for p in run.plot(o / f"{sc.name}", pdf)]
    s["timeseries"] = [str(p) for p in run.result.export(o / f"{sc.name}_timeseries")]
    write_json(o / f"{sc.name}_summary.json", s)
    if run.result.partial:
        raise PartialRun(f"simulation stopped early: {run.result.message}; partial results saved in {o}", s)
    return s


def cmd_simulate(args: argparse.Namespace) -> dict[str, Any]:
    check_name("scenario", args.scenario)
    if args.ensemble > 1 and args.reduced:
        raise BadInput("--ensemble: runs on the full FE rotor only, not with --reduced")
    try:
        s = run_simulate(
            args.rig,
            args.scenario,
            args.out,
            inputs=args.inputs,
            allow_other_rig=args.allow_other_rig,
            step=args.step,
            free_step=args.free_step,
            rub_step=args.rub_step,
            energy_audit=args.energy_audit,
            contact_form=args.contact_form,
            reduced=args.reduced,
            ensemble=args.ensemble,
            progress=not args.no_progress,
            pdf=args.pdf,
        )
    except PartialRun as exc:
        failed = exc.summary
        emit(args.json, failed, lambda: scenario_text(failed))
        raise
    emit(args.json, s, lambda: scenario_text(s))
    return s


def scenario_text(s: dict[str, Any]) -> str:
    lines = [
        f"{s['scenario']} ({s['paper_figure']}): paper {s['paper_outcome']}, relev {s['outcome']}",
        f"  wall {s['wall_time_s']:.2f} s for {s['simulated_time_s']:.2f} s simulated ({s['steps']} steps)",
    ]
    if "ensemble" in s:
        e = s["ensemble"]
        shares = ", ".join(f"{k} {v:.0%}" for k, v in e["shares"].items())
        lines.append(f"  ensemble of {e['runs']}: {'FRAGILE' if e['fragile'] else 'robust'}: {shares}")
    for name, v in s["tdb"].items():
        lines.append(
            f"  TDB-{name}: peak {v['peak_contact_force_N']:.0f} N, contact fraction {v['contact_fraction']:.3f}, "
            f"max rotor radius {v['max_rotor_radius_m'] * 1e3:.3f} mm"
        )
        for w, x in v["windows"].items():
            lines.append(
                f"    {w:<20} mean {x['mean_contact_force_N']:7.0f} N  peak {x['peak_contact_force_N']:7.0f} N  "
                f"radius {x['max_rotor_radius_m'] * 1e3:.3f} mm"
            )
    return "\n".join(lines)


def run_map(
    rig: str | None,
    out: str | Path,
    *,
    speeds: tuple[float, float, float] | list[float] = MAP_SPEEDS_RAD_S,
    masses_g: list[float] = MAP_MASSES_G,
    force: float = MAP_FORCE_N,
    duration: float = MAP_DURATION_S,
    observe: float = MAP_OBSERVE_S,
    workers: int | None = None,
    pdf: bool = False,
) -> dict[str, Any]:
    """Speed (FROM, TO, STEP rad/s) x unbalance (g per disk) map of persistent rub after a
    ``force`` N, ``duration`` s disturbance on Disk 2 (``out/coexistence.json`` and figures).

    The grid, the rig and the output folder are checked here, before the
    worker processes start, so a bad input is one message, not an error in
    each worker."""
    grid = speed_grid(speeds)
    a, b, step = speeds
    n_speeds = int(np.floor((b - a) / step + 0.5)) + 1
    if n_speeds * len(masses_g) > MAP_MAX_POINTS:
        raise BadInput(
            f"--speeds: STEP {step:g} gives {n_speeds} speeds x {len(masses_g)} masses, "
            f"more than the {MAP_MAX_POINTS} points of a map"
        )
    strictly_increasing("--masses-g", masses_g)
    masses = np.array(masses_g) * 1e-3
    marks = scenario_marks(rig)  # loads (and so checks) the rig in this process
    o = out_dir(out)
    try:
        m = coexistence_map(
            grid,
            masses,
            Disturbance("disk2", force, 0.5, duration, 90.0),
            observe,
            rig_path=rig,
            workers=workers,
        )
    except BrokenProcessPool as exc:
        raise CommandFailed(f"a worker process of the map died ({exc}); nothing written") from None
    d = m.to_dict()
    d["figures"] = [str(p) for p in m.plot(o / "coexistence", pdf, marks=marks)]
    write_json(o / "coexistence.json", d)
    return d


def speed_grid(speeds: tuple[float, float, float]) -> np.ndarray:
    """The speeds (rad/s) of ``--speeds FROM TO STEP``, ``TO`` included; a reversed range is refused."""
    a, b, step = speeds
    if b < a:
        raise BadInput(f"--speeds: TO ({b:g}) is below FROM ({a:g})")
    return np.arange(a, b + 0.5 * step, step)


def cmd_map(args: argparse.Namespace) -> dict[str, Any]:
    d = run_map(
        args.rig,
        args.out,
        speeds=args.speeds,
        masses_g=args.masses_g,
        force=args.force,
        duration=args.duration,
        observe=args.observe,
        workers=args.workers,
        pdf=args.pdf,
    )
    emit(args.json, d, lambda: map_text(d))
    return d


def map_text(d: dict[str, Any]) -> str:
    """The map as text (its ``map`` lines: :meth:`CoexistenceMap.text`)."""
    return "\n".join(d["map"])
