"""Subcommands of the time-domain work: simulate, map, results."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from relev.analysis.coexistence import coexistence_map
from relev.analysis.ensemble import EnsembleOptions
from relev.analysis.scenario import load_scenario
from relev.analysis.scenario_run import run_scenario, scenario_ensemble
from relev.cli import BadInput, CommandFailed, emit, out_dir
from relev.model.output import write_json
from relev.model.progress import log
from relev.model.reduction import reduce_rotor
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.inputs import Disturbance
from relev.model.simulation.runner import SimOptions
from relev.model.trajectory import InputTrajectory


def sim_options(args: argparse.Namespace, label: str) -> SimOptions:
    base = SimOptions()
    return SimOptions(
        step_s=args.step or base.step_s,
        contact_form=args.contact_form,
        progress=not getattr(args, "no_progress", False),
        progress_label=label,
    )


def cmd_simulate(args: argparse.Namespace) -> dict[str, Any]:
    rig = load_rig(args.rig)
    sc = load_scenario(args.scenario, rig)
    if args.ensemble < 1:
        raise BadInput(f"--ensemble: needs at least 1 run, got {args.ensemble}")
    if args.ensemble > 1 and args.reduced:
        raise BadInput("--ensemble: runs on the full FE rotor only, not with --reduced")
    rotor = build_rotor(rig)
    if args.reduced:
        rotor = reduce_rotor(rotor, rig)
    extra = []
    meta: dict[str, Any] = {"contact_form": args.contact_form}
    if args.inputs:
        tr = InputTrajectory.read(args.inputs, rig)
        extra.append(tr.to_table())
        meta["inputs_file"] = str(args.inputs)
        meta["inputs_metadata"] = tr.metadata
    opts = sim_options(args, f"simulate {sc.name}")
    run = run_scenario(sc, rig, rotor, opts, extra, meta)
    out = out_dir(args) / sc.name
    out.mkdir(parents=True, exist_ok=True)
    s = run.summary()
    if args.ensemble > 1:
        ens = scenario_ensemble(run, args.rig, opts, EnsembleOptions(runs=args.ensemble), args.inputs)
        s["ensemble"] = ens.to_dict()
    s["figures"] = [str(p) for p in run.plot(out / f"{sc.name}", args.pdf)]
    s["timeseries"] = [str(p) for p in run.result.export(out / f"{sc.name}_timeseries")]
    write_json(out / f"{sc.name}_summary.json", s)
    emit(args, s, lambda: scenario_text(s))
    if run.result.partial:
        raise CommandFailed(f"simulation stopped early: {run.result.message}; partial results saved in {out}")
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


def cmd_map(args: argparse.Namespace) -> dict[str, Any]:
    a, b, step = args.speeds
    speeds = np.arange(a, b + 0.5 * step, step)
    masses = np.array(args.masses_g) * 1e-3
    m = coexistence_map(
        speeds,
        masses,
        Disturbance("disk2", args.force, 0.5, args.duration, 90.0),
        args.observe,
        rig_path=args.rig,
        workers=args.workers,
    )
    out = out_dir(args)
    d = m.to_dict()
    d["figures"] = [str(p) for p in m.plot(out / "coexistence", args.pdf, marks=scenario_marks(args.rig))]
    write_json(out / "coexistence.json", d)
    emit(args, d, m.text)
    return d


def scenario_marks(rig_path: str | None) -> list[tuple[float, float, str]]:
    """(speed, unbalance, name) of the constant-speed paper scenarios, for maps."""
    rig = load_rig(rig_path)
    marks = []
    for name in ("fig4", "fig5", "fig6", "fig7"):
        sc = load_scenario(name, rig)
        if not sc.speed.times_s[1:]:
            marks.append((sc.speed.speeds_rad_s[0], sc.unbalance_spec.mass_per_disk_kg, name))
    return marks


RESULT_PARTS = (
    "amb",
    "campbell",
    "bode",
    "reduce",
    "scenarios",
    "map",
    "schedules",
    "recover",
    "reduction_replay",
    "atlas",
    "robustness",
)
ROBUSTNESS_SAMPLES = 200
# case -> re-planned samples: each is one OCP solve (10 min or more with the contact window),
# so the closed-loop arm runs on the first few
ROBUSTNESS_CASES = {"m22g": 16}
# each with the inputs its case file gives (a TDB-only run is a case of its own)
RESULT_CASES = ("m22g", "m24g", "m24g_tdb", "m22g_tdb", "m13p5g")
# the TDB-only cases: TDB schedules beyond the paper's from their OCP start
SCHEDULE_CASES = ("m22g_tdb", "m24g_tdb")
# cases solved from a trajectory the schedules part writes (file under the results root):
# the follow-the-rotor guess cannot free the 24 g rotor with the TDBs alone
RESULT_GUESSED_CASES = {"m24g_tdb_long": "schedules/m24g_tdb/fastest_stroke_recovery.npz"}


def _results_recover(args: argparse.Namespace, root: Path) -> dict[str, Any]:
    from relev.model.simulation.assembly import build_sim_model
    from relev.ocp.case import load_case
    from relev.ocp.recover import NothingToRecover, recover

    missing = [root / rel for rel in RESULT_GUESSED_CASES.values() if not (root / rel).exists()]
    if missing:
        raise BadInput(f"{missing[0]}: missing; a recovery case starts from it (run relev results --only schedules first)")
    rig = load_rig(args.rig)
    rotor = build_rotor(rig)
    sm = build_sim_model(rig, rotor)
    out = {}
    for name in (*RESULT_CASES, *RESULT_GUESSED_CASES):
        case = load_case(name, rig)
        path = root / RESULT_GUESSED_CASES[name] if name in RESULT_GUESSED_CASES else None
        log(f"results: recovery {name} ({case.inputs})" + (f" from {path}" if path else ""))
        guess = InputTrajectory.read(path, rig) if path else None
        key = f"{name}_{case.inputs}"
        try:
            out[key] = recover(case, rig, rotor, sm, root / "recovery", args.pdf, guess=guess).summary()
        except NothingToRecover as exc:
            out[key] = {"nothing_to_recover": str(exc)}
    for name in ("p7p5g", "p10g"):
        case = load_case(name, rig)
        try:
            recover(case, rig, rotor, sm, root / "recovery", args.pdf)
        except NothingToRecover as exc:
            msg = {"case": name, "nothing_to_recover": True, "message": str(exc)}
            write_json(root / "recovery" / f"{name}_nothing_to_recover.json", msg)
            out[name] = msg
    return out


def cmd_results(args: argparse.Namespace) -> dict[str, Any]:
    from relev import linear_commands as lc
    from relev.results_index import write_index

    parts = args.only or list(RESULT_PARTS)
    unknown = sorted(set(parts) - {*RESULT_PARTS, "index"})
    if unknown:
        raise BadInput(f"--only: unknown part(s) {', '.join(unknown)}; choose from {', '.join(RESULT_PARTS)} or index")
    root = Path(args.out)
    done: dict[str, Any] = {}

    def sub(name: str, **extra: Any) -> argparse.Namespace:
        ns = argparse.Namespace(rig=args.rig, out=str(root / name), json=False, pdf=args.pdf)
        for k, v in extra.items():
            setattr(ns, k, v)
        return ns

    if "amb" in parts:
        log("results: AMB loop")
        done["amb"] = lc.cmd_amb(sub("amb", design=False))
    if "campbell" in parts:
        log("results: Campbell diagram")
        done["campbell"] = lc.cmd_campbell(sub("campbell", max_speed=3000.0))
    if "bode" in parts:
        log("results: Figure 2")
        done["bode"] = lc.cmd_bode(sub("figure2", bearing="equivalent"))
        done["bode_controller"] = lc.cmd_bode(sub("figure2", bearing="controller"))
    if "reduce" in parts:
        log("results: reduction")
        done["reduce"] = lc.cmd_reduce(sub("reduction", cutoff=6000.0))
    if "scenarios" in parts:
        rig = load_rig(args.rig)
        rotor = build_rotor(rig)
        for name in ("fig3", "fig4", "fig5", "fig6", "fig7"):
            sc = load_scenario(name, rig)
            opts = SimOptions(progress_label=f"results {name}")
            run = run_scenario(sc, rig, rotor, opts)
            out = root / "scenarios"
            s = run.summary()
            s["ensemble"] = scenario_ensemble(run, args.rig, opts, EnsembleOptions()).to_dict()
            s["figures"] = [str(p) for p in run.plot(out / name, args.pdf)]
            write_json(out / f"{name}_summary.json", s)
            done[name] = s
    if "map" in parts:
        log("results: co-existence map")
        done["map"] = cmd_map(
            sub(
                "coexistence",
                speeds=(850.0, 1300.0, 25.0),
                masses_g=[7.5, 10, 12.5, 15, 17.5, 20, 22.5, 25],
                force=600.0,
                duration=0.1,
                observe=1.0,
                workers=None,
            )
        )
    if "schedules" in parts:
        from relev import ocp_commands as oc

        for name in SCHEDULE_CASES:
            log(f"results: TDB-only schedules {name}")
            done[f"schedules_{name}"] = oc.cmd_schedules(sub("schedules", case=name, strokes_mm=oc.STROKE_SCAN_MM))
    if "recover" in parts:
        done["recover"] = _results_recover(args, root)
    if "reduction_replay" in parts:
        from relev import ocp_commands as oc

        # every exported recovery trajectory, from its own case's start
        for p in sorted((root / "recovery").glob("*/optimal_inputs.npz")):
            name = json.loads((p.parent / "summary.json").read_text())["case"]
            log(f"results: reduction replay {name}")
            ns = sub("reduction_replay", case=name, trajectory=str(p), cutoffs_rad_s=oc.REDUCTION_CUTOFFS_RAD_S)
            done[f"reduction_replay_{name}"] = oc.cmd_reduction_replay(ns)
    if "atlas" in parts:
        from relev import sweep_commands as wc

        log("results: recoverability atlas")
        done["atlas"] = wc.cmd_sweep(sub("atlas", spec="atlas", scheduler=None, workers=None))
    if "robustness" in parts:
        from relev import sweep_commands as wc

        for name, replanned in ROBUSTNESS_CASES.items():
            log(f"results: robustness {name}")
            ns = sub(
                "robustness",
                case=name,
                samples=ROBUSTNESS_SAMPLES,
                seed=0,
                trajectory=None,
                step=1e-5,
                replan_samples=replanned,
            )
            ns.recovery_dir, ns.scheduler, ns.workers = str(root / "recovery"), None, None
            done[f"robustness_{name}"] = wc.cmd_robustness(ns)
    write_index(root)
    emit(args, {"written": sorted(done)}, lambda: f"results regenerated in {root}: {', '.join(sorted(done))}")
    return done
