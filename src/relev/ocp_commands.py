"""Subcommands on the OCP cases: recover; schedules (TDB-only schedules from a case's OCP start);
reduction-replay (a case's trajectory on the full and on reduced rotors)."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from relev.cli import BadInput, CommandFailed, emit, out_dir
from relev.model.output import write_json
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.assembly import build_sim_model
from relev.model.trajectory import InputTrajectory
from relev.ocp.case import load_case
from relev.ocp.recover import NothingToRecover, check_origin, recover, replay_setup
from relev.ocp.setup import case_rub

REDUCTION_CUTOFFS_RAD_S = [3000.0, 6000.0, 12000.0, 30000.0, 60000.0, 100000.0]
"""The cutoffs of ``relev reduction-replay``: the OCP's default 3000 rad/s up to
the time scale of an impact (40-60 us), where the contact peaks converge."""

STROKE_SCAN_MM = [0.1, 0.125, 0.15, 0.2]
"""The TDB strokes (mm) of ``relev schedules``' follow scan: the rig's 0.1 mm and up to twice it."""


def cmd_recover(args: argparse.Namespace) -> dict[str, Any]:
    rig = load_rig(args.rig)
    case = load_case(args.case, rig)
    if args.inputs:
        case = case.with_inputs(args.inputs)
    if args.objective:
        case = dataclasses.replace(case, objective=args.objective)
    rotor = build_rotor(rig)
    sm = build_sim_model(rig, rotor)
    out = out_dir(args)
    try:
        guess = InputTrajectory.read(args.guess, rig) if args.guess else None
        rec = recover(case, rig, rotor, sm, out, args.pdf, progress=True, guess=guess)
    except NothingToRecover as exc:
        msg = str(exc)
        emit(args, {"case": case.name, "nothing_to_recover": True, "message": msg}, lambda: msg)
        raise CommandFailed(msg) from None
    s = rec.summary()
    write_json(out / f"{case.name}_{case.inputs}" / "summary.json", s)
    emit(args, s, lambda: recovery_text(s))
    if not rec.solution.success:
        raise CommandFailed(f"the OCP for case {case.name} did not converge ({rec.solution.status}); nothing exported")
    return s


def recovery_text(s: dict[str, Any]) -> str:
    o = s["ocp"]
    lines = [
        f"case {s['case']} ({s['description']}), inputs {s['inputs']}",
        f"  OCP: {o['status']} ({'converged' if o['success'] else 'NOT converged'}), {o['n_variables']} variables, "
        f"iterations {o['iterations_per_stage']}, {o['solve_time_s']:.1f} s; complementarity "
        f"{o['complementarity_residual_N']:.2g} N / {o['complementarity_residual_m']:.2g} m; "
        f"predicted peak {o['predicted_peak_contact_force_N']:.0f} N",
    ]
    if "replay" in s:
        r = s["replay"]
        end = r["time_to_contact_free_s"]
        lines.append(
            f"  replay: contact-free at end {r['contact_free_at_end']}, peak {r['peak_contact_force_N']:.0f} N, "
            f"contact-free after {end * 1e3:.1f} ms"
            if end is not None
            else f"  replay: contact-free at end {r['contact_free_at_end']}, peak {r['peak_contact_force_N']:.0f} N"
        )
    if "replay_ocp_rotor" in s:
        r = s["replay_ocp_rotor"]
        lines.append(
            f"  replay on the OCP's rotor ({r['rotor_dof']} dof): contact-free at end {r['contact_free_at_end']}, "
            f"peak {r['peak_contact_force_N']:.0f} N"
        )
    for name, v in s["strategies"].items():
        lines.append(
            f"  paper strategy {name}: contact-free at end {v['contact_free_at_end']}, peak {v['peak_contact_force_N']:.0f} N"
        )
    return "\n".join(lines)


def cmd_reduction_replay(args: argparse.Namespace) -> dict[str, Any]:
    """A trajectory of the case replayed from its OCP start on the full
    rotor and on the rotor reduced at each cutoff
    (:mod:`relev.analysis.reduction_replay`)."""
    from relev.analysis.reduction_replay import replay_on_reductions

    rig = load_rig(args.rig)
    case = load_case(args.case, rig)
    bad = [c for c in args.cutoffs_rad_s if c <= 0.0]
    if bad:
        raise BadInput(f"--cutoffs-rad-s: {bad} are not positive")
    tr = InputTrajectory.read(args.trajectory, rig)
    check_origin(case, tr)
    rotor = build_rotor(rig)
    sm = build_sim_model(rig, rotor)
    study = replay_on_reductions(
        rig, rotor, sm, case_rub(case, rig, sm).state, replay_setup(case, rig, tr), args.cutoffs_rad_s, progress=True
    )
    out = out_dir(args) / case.name
    s = {"case": case.name, "rig_hash": rig.hash, "trajectory": args.trajectory, "ocp_cutoff_rad_s": case.reduction_cutoff_rad_s}
    s.update(study.summary())
    s["figures"] = [str(p) for p in study.plot(out / "reduction_replay", args.pdf)]
    write_json(out / "summary.json", s)
    emit(args, s, lambda: reduction_replay_text(s))
    return s


def reduction_replay_text(s: dict[str, Any]) -> str:
    def row(label: str, r: dict[str, Any]) -> str:
        parts = []
        for n, v in r["tdbs"].items():
            imp = (
                "none"
                if v["first_impact_peak_N"] is None
                else f"{v['first_impact_peak_N']:.0f} N at {v['first_impact_start_s'] * 1e3:.2f} ms"
            )
            parts.append(f"TDB-{n} peak {v['peak_contact_force_N']:.0f} N, first impact {imp}")
        return f"  {label}: " + "; ".join(parts)

    lines = [
        f"case {s['case']}: {s['trajectory']} on the full rotor and reduced rotors (the OCP's: {s['ocp_cutoff_rad_s']:g} rad/s)"
    ]
    lines.append(row(f"full ({s['full']['rotor_dof']} dof)", s["full"]))
    lines += [row(f"{r['cutoff_rad_s']:g} rad/s ({r['rotor_dof']} dof)", r) for r in s["reduced"]]
    return "\n".join(lines)


def cmd_schedules(args: argparse.Namespace) -> dict[str, Any]:
    """TDB-only schedules (:mod:`relev.analysis.tdb_schedules`) from the state where
    the case's OCP starts, and the follow schedules at other TDB strokes."""
    from relev.analysis.tdb_schedules import run_schedules, schedule_family, stroke_scan

    rig = load_rig(args.rig)
    case = load_case(args.case, rig)
    bad = [mm for mm in args.strokes_mm if not 0.0 < mm * 1e-3 < rig.tdb.clearance_m]
    if bad:
        raise BadInput(f"--strokes-mm: {bad} outside (0, {rig.tdb.clearance_m * 1e3:g}) mm, the TDB clearance")
    rotor = build_rotor(rig)
    sm = build_sim_model(rig, rotor)
    rub = case_rub(case, rig, sm)
    state, rubbing = rub.state, rub.rubbing
    if not rubbing:
        raise CommandFailed(f"case {case.name}: no TDB in contact where its OCP starts; nothing to free")
    first = max(rubbing, key=lambda n: float(state.lam[sm.tdb_names.index(n)]))
    ub = case.unbalance.unbalance(rig)
    family = schedule_family(sm.tdb_names, first)
    study = run_schedules(sm, state, ub, case.speed_rad_s, family, label=f"schedules {case.name}")
    follow = [s for s in family if s.kind == "follow"]
    strokes = [mm * 1e-3 for mm in args.strokes_mm]
    scan = stroke_scan(rig, sm, state, ub, case.speed_rad_s, strokes, follow, base=study)
    out = out_dir(args) / case.name
    s = {
        "case": case.name,
        "rig_hash": rig.hash,
        "rubbing_at_start": rubbing,
        "schedules": study.summary(),
        "stroke_scan": scan.summary(),
    }
    s["figures"] = [str(p) for p in study.plot(out / "schedules", args.pdf) + scan.plot(out / "stroke_scan", args.pdf)]
    fastest = study.fastest_recovery()
    if fastest is not None:
        # open-loop by construction, so it can seed an OCP from the same start (recover --guess)
        meta = {"case": case.name}
        traj = study.trajectory(fastest, sm, meta)
        s["fastest_stroke_recovery_inputs"] = [str(p) for p in traj.write(out / "fastest_stroke_recovery", rig)]
    write_json(out / "summary.json", s)
    emit(args, s, lambda: schedules_text(s))
    return s


def schedules_text(s: dict[str, Any]) -> str:
    lines = [f"case {s['case']}: TDB-only schedules from the OCP start (rubbing: {', '.join(s['rubbing_at_start'])})"]
    for part in ("schedules", "stroke_scan"):
        for f in s[part]["by_family"]:
            lines.append(
                f"  {f['kind']} {'+'.join(f['tdbs'])}, stroke {f['stroke_m'] * 1e3:g} mm: "
                f"{f['recovered']} of {f['schedules']} recover"
            )
    return "\n".join(lines)
