"""Subcommands of the optimal recovery: recover."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from model.output import write_json
from model.rig import load_rig
from model.rotor import build_rotor
from model.simulation.assembly import build_sim_model
from model.trajectory import InputTrajectory
from ocp.case import load_case
from ocp.recover import NothingToRecover, recover
from relev.cli import CommandFailed, emit, out_dir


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
    for name, v in s["strategies"].items():
        lines.append(
            f"  paper strategy {name}: contact-free at end {v['contact_free_at_end']}, peak {v['peak_contact_force_N']:.0f} N"
        )
    return "\n".join(lines)
