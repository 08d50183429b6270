"""Subcommands on the OCP cases: recover; schedules (TDB-only schedules from a case's OCP start);
reduction-replay (a case's trajectory on the full and on reduced rotors).

``run_*`` takes the rig file (``None``: the embedded Bath rig), the case
(name or file), the output directory and keyword options and returns the
summary; ``cmd_*`` is the subcommand around it.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from relev.command import BadInput, CommandFailed, check_name, emit, out_dir
from relev.defaults import REDUCTION_CUTOFFS_RAD_S, STROKE_SCAN_MM
from relev.model.output import write_json
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.assembly import build_sim_model
from relev.model.trajectory import InputTrajectory
from relev.ocp.case import load_case
from relev.ocp.recover import NothingToRecover, check_origin, recover
from relev.ocp.replay import replay_setup
from relev.ocp.start import case_rub


class NothingToFree(CommandFailed):
    """The case's disturbance does not leave the rotor in contact (``case``: its name)."""

    def __init__(self, message: str, case: str) -> None:
        super().__init__(message)
        self.case = case


class NotConverged(CommandFailed):
    """The OCP of a case did not converge; nothing exported (``summary`` has the run)."""

    def __init__(self, message: str, summary: dict[str, Any]) -> None:
        super().__init__(message)
        self.summary = summary


def run_recover(
    rig: str | None,
    case: str | Path,
    out: str | Path,
    *,
    inputs: str | None = None,
    objective: str | None = None,
    guess: str | None = None,
    allow_other_rig: bool = False,
    pdf: bool = False,
) -> dict[str, Any]:
    """Optimal recovery of a case (OCP, export, high-fidelity replay, paper strategies) into
    ``out/<case>/``. ``inputs`` and ``objective`` (None: the case's) override the case
    file; ``guess`` warm-starts from a trajectory file (of another rig only with
    ``allow_other_rig``), which must start where the case's OCP starts.

    Raises :class:`NothingToFree` when the case does not rub, and
    :class:`NotConverged` (after writing the summary) when the OCP does not converge.
    """
    # every input first, then the output folder, then the work
    r = load_rig(rig)
    c = load_case(case, r)
    if inputs:
        c = c.with_inputs(inputs)
    if objective:
        c = dataclasses.replace(c, objective=objective)
    g = InputTrajectory.read(guess, r, allow_other_rig) if guess else None
    if g is not None:
        check_origin(c, g)
    o = out_dir(out)
    rotor = build_rotor(r)
    sm = build_sim_model(r, rotor)
    try:
        rec = recover(c, r, rotor, sm, o, pdf, progress=True, guess=g)
    except NothingToRecover as exc:
        raise NothingToFree(str(exc), c.name) from None
    s = rec.summary()
    write_json(o / c.name / "summary.json", s)
    if not rec.solution.success:
        raise NotConverged(f"the OCP for case {c.name} did not converge ({rec.solution.status}); nothing exported", s)
    return s


def cmd_recover(args: argparse.Namespace) -> dict[str, Any]:
    check_name("case", args.case, "--case")
    try:
        s = run_recover(
            args.rig,
            args.case,
            args.out,
            inputs=args.inputs,
            objective=args.objective,
            guess=args.guess,
            allow_other_rig=args.allow_other_rig,
            pdf=args.pdf,
        )
    except NothingToFree as exc:
        msg = str(exc)
        emit(args.json, {"case": exc.case, "nothing_to_recover": True, "message": msg}, lambda: msg)
        raise
    except NotConverged as exc:
        failed = exc.summary
        emit(args.json, failed, lambda: recovery_text(failed))
        raise
    emit(args.json, s, lambda: recovery_text(s))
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
    files = [Path(f) for f in s.get("files", [])]
    if files:
        lines.append(f"  wrote in {files[0].parent}: {', '.join(f.name for f in files)}, summary.json")
    return "\n".join(lines)


def run_reduction_replay(
    rig: str | None,
    case: str | Path,
    trajectory: str,
    out: str | Path,
    *,
    cutoffs_rad_s: list[float] = REDUCTION_CUTOFFS_RAD_S,
    allow_other_rig: bool = False,
    pdf: bool = False,
) -> dict[str, Any]:
    """A trajectory of the case replayed from its OCP start on the full
    rotor and on the rotor reduced at each cutoff
    (:mod:`relev.analysis.reduction_replay`), into ``out/<case>/``; a
    trajectory of another rig only with ``allow_other_rig``."""
    from relev.analysis.reduction_replay import replay_on_reductions

    r = load_rig(rig)
    c = load_case(case, r)
    tr = InputTrajectory.read(trajectory, r, allow_other_rig)
    check_origin(c, tr)
    o = out_dir(out) / c.name
    rotor = build_rotor(r)
    sm = build_sim_model(r, rotor)
    study = replay_on_reductions(r, rotor, sm, case_rub(c, r, sm).state, replay_setup(c, r, tr), cutoffs_rad_s, progress=True)
    s = {"case": c.name, "rig_hash": r.hash, "trajectory": trajectory, "ocp_cutoff_rad_s": c.reduction_cutoff_rad_s}
    s.update(study.summary())
    s["figures"] = [str(p) for p in study.plot(o / "reduction_replay", pdf)]
    write_json(o / "summary.json", s)
    return s


def cmd_reduction_replay(args: argparse.Namespace) -> dict[str, Any]:
    check_name("case", args.case, "--case")
    s = run_reduction_replay(
        args.rig,
        args.case,
        args.trajectory,
        args.out,
        cutoffs_rad_s=args.cutoffs_rad_s,
        allow_other_rig=args.allow_other_rig,
        pdf=args.pdf,
    )
    emit(args.json, s, lambda: reduction_replay_text(s))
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


def run_schedules(
    rig: str | None,
    case: str | Path,
    out: str | Path,
    *,
    strokes_mm: list[float] = STROKE_SCAN_MM,
    pdf: bool = False,
    formats: tuple[str, ...] = ("csv", "mat", "npz"),
) -> dict[str, Any]:
    """TDB-only schedules (:mod:`relev.analysis.tdb_schedules`) from the state where
    the case's OCP starts, and the follow schedules at other TDB strokes, into ``out/<case>/``;
    the fastest recovering stroke schedule as an input trajectory in each of ``formats``."""
    from relev.analysis.tdb_schedule import schedule_family
    from relev.analysis.tdb_schedules import run_schedules as run_family
    from relev.analysis.tdb_schedules import stroke_scan

    r = load_rig(rig)
    c = load_case(case, r)
    bad = [mm for mm in strokes_mm if not 0.0 < mm * 1e-3 < r.tdb.clearance_m]
    if bad:
        raise BadInput(f"--strokes-mm: {bad} outside (0, {r.tdb.clearance_m * 1e3:g}) mm, the TDB clearance")
    o = out_dir(out) / c.name
    rotor = build_rotor(r)
    sm = build_sim_model(r, rotor)
    rub = case_rub(c, r, sm)
    state, rubbing = rub.state, rub.rubbing
    if not rubbing:
        raise CommandFailed(f"case {c.name}: no TDB in contact where its OCP starts; nothing to free")
    first = max(rubbing, key=lambda n: float(state.lam[sm.tdb_names.index(n)]))
    ub = c.unbalance.unbalance(r)
    family = schedule_family(sm.tdb_names, first)
    study = run_family(sm, state, ub, c.speed_rad_s, family, label=f"schedules {c.name}")
    follow = [s for s in family if s.kind == "follow"]
    strokes = [mm * 1e-3 for mm in strokes_mm]
    scan = stroke_scan(r, sm, state, ub, c.speed_rad_s, strokes, follow, base=study)
    s = {
        "case": c.name,
        "rig_hash": r.hash,
        "rubbing_at_start": rubbing,
        "schedules": study.summary(),
        "stroke_scan": scan.summary(),
    }
    s["figures"] = [str(p) for p in study.plot(o / "schedules", pdf) + scan.plot(o / "stroke_scan", pdf)]
    fastest = study.fastest_recovery()
    if fastest is not None:
        # open-loop by construction, so it can seed an OCP from the same start (recover --guess)
        meta = {"case": c.name}
        traj = study.trajectory(fastest, sm, meta)
        s["fastest_stroke_recovery_inputs"] = [str(p) for p in traj.write(o / "fastest_stroke_recovery", r, formats)]
    write_json(o / "summary.json", s)
    return s


def cmd_schedules(args: argparse.Namespace) -> dict[str, Any]:
    check_name("case", args.case, "--case")
    s = run_schedules(args.rig, args.case, args.out, strokes_mm=args.strokes_mm, pdf=args.pdf)
    emit(args.json, s, lambda: schedules_text(s))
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
