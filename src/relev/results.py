"""``relev results``: regenerate the committed ``results/`` (figures, summaries, index).

Each part calls the commands' functions (``run_*`` in ``relev.*_commands``)
with the results' own options; the parts and the cases they run are in
:mod:`relev.defaults`. The OCP and Dask parts import their modules only when
they run.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from relev import linear_commands as lc
from relev import sim_commands as sc
from relev.analysis.ensemble import EnsembleOptions
from relev.analysis.scenario import load_scenario
from relev.analysis.scenario_run import run_scenario, scenario_ensemble
from relev.command import BadInput, available, emit, out_dir
from relev.defaults import (
    CAMPBELL_MAX_SPEED_RAD_S,
    MAP_DURATION_S,
    MAP_FORCE_N,
    MAP_OBSERVE_S,
    REDUCE_CUTOFF_RAD_S,
    REDUCTION_CUTOFFS_RAD_S,
    RESULT_CASES,
    RESULT_GUESSED_CASES,
    RESULT_MAP_MASSES_G,
    RESULT_MAP_SPEEDS_RAD_S,
    RESULT_MAYBE_NOTHING_CASES,
    RESULT_ORBIT_SPEEDS_RAD_S,
    RESULT_PARTS,
    RESULT_SCENARIOS,
    ROBUSTNESS_ALONE,
    ROBUSTNESS_CASES,
    ROBUSTNESS_KINDS,
    ROBUSTNESS_SAMPLES,
    ROBUSTNESS_SEED,
    ROBUSTNESS_STEP_S,
    SCHEDULE_CASES,
    STROKE_SCAN_MM,
)
from relev.model.output import write_json
from relev.model.progress import log
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.runner import SimOptions
from relev.model.trajectory import InputTrajectory
from relev.results_index import write_index

# committed trajectories are NPZ only; `relev convert FILE` writes the CSV and MAT
RESULT_FORMATS = ("npz",)


def unknown_parts(parts: Sequence[str]) -> list[str]:
    """The names in ``parts`` that are neither a part of the results nor ``index``."""
    return sorted(set(parts) - {*RESULT_PARTS, "index"})


def _scenarios(rig: str | None, root: Path, pdf: bool) -> dict[str, Any]:
    """The paper's scenarios, each with its ensemble, into ``root/scenarios``."""
    r = load_rig(rig)
    rotor = build_rotor(r)
    done = {}
    for name in RESULT_SCENARIOS:
        scen = load_scenario(name, r)
        opts = SimOptions.adaptive(progress_label=f"results {name}")
        run = run_scenario(scen, r, rotor, opts)
        out = root / "scenarios"
        s = run.summary()
        s["ensemble"] = scenario_ensemble(run, rig, opts, EnsembleOptions()).to_dict()
        s["figures"] = [str(p) for p in run.plot(out / name, pdf)]
        write_json(out / f"{name}_summary.json", s)
        done[name] = s
    return done


def _recover(rig: str | None, root: Path, pdf: bool, cases: Sequence[str] | None = None) -> dict[str, Any]:
    """Every recovery case (or those of ``cases``) into ``root/recovery`` (one rotor and
    simulator model for all)."""
    from relev.model.simulation.assembly import build_sim_model
    from relev.ocp.case import load_case
    from relev.ocp.recover import NothingToRecover, recover

    keep = _chosen(cases)
    guessed = {n: rel for n, rel in RESULT_GUESSED_CASES.items() if keep(n)}
    missing = [root / rel for rel in guessed.values() if not (root / rel).exists()]
    if missing:
        raise BadInput(f"{missing[0]}: missing; a recovery case starts from it (run relev results --only schedules first)")
    r = load_rig(rig)
    rotor = build_rotor(r)
    sm = build_sim_model(r, rotor)
    out = {}
    for name in [n for n in (*RESULT_CASES, *guessed) if keep(n)]:
        case = load_case(name, r)
        path = root / RESULT_GUESSED_CASES[name] if name in RESULT_GUESSED_CASES else None
        log(f"results: recovery {name} ({case.inputs})" + (f" from {path}" if path else ""))
        guess = InputTrajectory.read(path, r) if path else None
        try:
            out[name] = recover(case, r, rotor, sm, root / "recovery", pdf, guess=guess, formats=RESULT_FORMATS).summary()
        except NothingToRecover as exc:
            out[name] = {"nothing_to_recover": str(exc)}
    for name in [n for n in RESULT_MAYBE_NOTHING_CASES if keep(n)]:
        case = load_case(name, r)
        try:
            recover(case, r, rotor, sm, root / "recovery", pdf, formats=RESULT_FORMATS)
        except NothingToRecover as exc:
            msg = {"case": name, "nothing_to_recover": True, "message": str(exc)}
            write_json(root / "recovery" / f"{name}_nothing_to_recover.json", msg)
            out[name] = msg
    return out


def _chosen(cases: Sequence[str] | None) -> Callable[[str], bool]:
    """Whether a case takes part: every case without ``cases``, else those named."""
    return (lambda name: True) if cases is None else (lambda name: name in cases)


def run_results(
    rig: str | None,
    out: str | Path,
    *,
    only: Sequence[str] | None = None,
    cases: Sequence[str] | None = None,
    pdf: bool = False,
    echo: bool = True,
) -> dict[str, Any]:
    """Regenerate the parts ``only`` (None: all of :data:`RESULT_PARTS`) under ``out``, then
    the index ``out/README.md``; ``only=["index"]`` writes the index alone. ``cases``
    (None: all) restricts the case-based parts (schedules, recover, reduction_replay,
    robustness) to those cases. With ``echo`` each part's text summary goes to stdout.
    Returns the summaries by part."""
    keep = _chosen(cases)
    parts = list(only) if only else list(RESULT_PARTS)
    unknown = unknown_parts(parts)
    if unknown:
        raise ValueError(f"unknown part(s) {', '.join(unknown)}")
    root = Path(out)
    done: dict[str, Any] = {}

    def part(key: str, summary: dict[str, Any], text: Callable[[dict[str, Any]], str]) -> None:
        done[key] = summary
        if echo:
            sys.stdout.write(text(summary) + "\n")

    if "amb" in parts:
        log("results: AMB loop")
        part("amb", lc.run_amb(rig, root / "amb", pdf=pdf), lc.amb_text)
    if "campbell" in parts:
        log("results: Campbell diagram")
        part("campbell", lc.run_campbell(rig, root / "campbell", max_speed=CAMPBELL_MAX_SPEED_RAD_S, pdf=pdf), lc.campbell_text)
    if "bode" in parts:
        log("results: Figure 2")
        part("bode", lc.run_bode(rig, root / "figure2", bearing="equivalent", pdf=pdf), lc.bode_text)
        part("bode_controller", lc.run_bode(rig, root / "figure2", bearing="controller", pdf=pdf), lc.bode_text)
    if "reduce" in parts:
        log("results: reduction")
        part("reduce", lc.run_reduce(rig, root / "reduction", cutoff=REDUCE_CUTOFF_RAD_S), lc.reduce_text)
    if "scenarios" in parts:
        done.update(_scenarios(rig, root, pdf))
    if "map" in parts:
        log("results: co-existence map")
        d = sc.run_map(
            rig,
            root / "coexistence",
            speeds=RESULT_MAP_SPEEDS_RAD_S,
            masses_g=RESULT_MAP_MASSES_G,
            force=MAP_FORCE_N,
            duration=MAP_DURATION_S,
            observe=MAP_OBSERVE_S,
            workers=None,
            pdf=pdf,
        )
        part("map", d, sc.map_text)
    if "orbits" in parts:
        from relev import orbit_commands as rc

        log("results: periodic orbits")
        d = rc.run_orbits(
            rig, root / "orbits", speeds=RESULT_ORBIT_SPEEDS_RAD_S, masses_g=RESULT_MAP_MASSES_G, validate=True, pdf=pdf
        )
        part("orbits", d, rc.orbits_text)
        log("results: sensitivity of the rub fold")
        part("sensitivity", rc.run_sensitivity(rig, root / "orbits", pdf=pdf), rc.sensitivity_text)
    if "schedules" in parts:
        from relev import ocp_commands as oc

        for name in [n for n in SCHEDULE_CASES if keep(n)]:
            log(f"results: TDB-only schedules {name}")
            d = oc.run_schedules(rig, name, root / "schedules", strokes_mm=STROKE_SCAN_MM, pdf=pdf, formats=RESULT_FORMATS)
            part(f"schedules_{name}", d, oc.schedules_text)
    if "recover" in parts:
        done["recover"] = _recover(rig, root, pdf, cases)
    if "reduction_replay" in parts:
        from relev import ocp_commands as oc

        # every exported recovery trajectory, from its own case's start
        for p in sorted((root / "recovery").glob("*/optimal_inputs.npz")):
            name = json.loads((p.parent / "summary.json").read_text())["case"]
            if not keep(name):
                continue
            log(f"results: reduction replay {name}")
            d = oc.run_reduction_replay(
                rig, name, str(p), root / "reduction_replay", cutoffs_rad_s=REDUCTION_CUTOFFS_RAD_S, pdf=pdf
            )
            part(f"reduction_replay_{name}", d, oc.reduction_replay_text)
    if "atlas" in parts:
        from relev import sweep_commands as wc

        log("results: recoverability atlas")
        d = wc.run_sweep(rig, "atlas", root / "atlas", scheduler=None, workers=None, pdf=pdf, recompute_stale=True)
        part("atlas", d, wc.sweep_text)
    if "robustness" in parts:
        from relev import sweep_commands as wc

        # the whole studies, then the one-perturbation ones: (part, case, options)
        studies = [
            (
                f"robustness_{name}",
                name,
                {
                    "samples": ROBUSTNESS_SAMPLES,
                    "replan_samples": replanned,
                    "without_plan": not (root / "recovery" / name / "optimal_inputs.npz").exists(),
                },
            )
            for name, replanned in ROBUSTNESS_CASES.items()
        ]
        studies += [
            (f"robustness_{name}_{kind}", name, {"samples": n, "without_plan": True, "perturb": (kind,)})
            for name, n in ROBUSTNESS_ALONE.items()
            for kind in ROBUSTNESS_KINDS
        ]
        for label, name, options in [s for s in studies if keep(s[1])]:
            alone = f", {options['perturb'][0]} alone" if "perturb" in options else ""
            log(f"results: robustness {name}{alone}")
            d = wc.run_robustness(
                rig,
                name,
                root / "robustness",
                seed=ROBUSTNESS_SEED,
                trajectory=None,
                recovery_dir=str(root / "recovery"),
                step=ROBUSTNESS_STEP_S,
                scheduler=None,
                workers=None,
                pdf=pdf,
                **options,
            )
            part(label, d, wc.robustness_text)
    write_index(root)
    return done


def cmd_results(args: argparse.Namespace) -> dict[str, Any]:
    unknown = unknown_parts(args.only or [])
    if unknown:
        raise BadInput(f"--only: unknown part(s) {', '.join(unknown)}; choose from {', '.join(RESULT_PARTS)} or index")
    if args.cases:
        known = available("case")
        bad = [c for c in args.cases if c not in known]
        if bad:
            raise BadInput(f"--cases: no case {', '.join(bad)}; the cases are {', '.join(known)}")
    # the rig and the output folder are checked before the first part starts
    load_rig(args.rig)
    out_dir(args.out)
    done = run_results(args.rig, args.out, only=args.only, cases=args.cases, pdf=args.pdf, echo=not args.json)
    root = Path(args.out)
    emit(args.json, {"written": sorted(done)}, lambda: f"results regenerated in {root}: {', '.join(sorted(done))}")
    return done
