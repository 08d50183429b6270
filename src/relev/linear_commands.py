"""Subcommands of the linear analyses: rig, amb, campbell, bode, reduce.

Each ``run_*`` takes the rig file (``None``: the embedded Bath rig), the
output directory and keyword options, writes its files and returns the
summary; ``cmd_*`` is the subcommand: it unpacks the parsed arguments, runs,
and prints the summary (``*_text`` without ``--json``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from relev.analysis.amb_design import design_controller, gains_toml
from relev.analysis.amb_loop import analyse_amb_loop
from relev.analysis.campbell import campbell, plot_campbell
from relev.analysis.closed_loop import closed_loop_over_speed
from relev.analysis.reduction_check import reduction_report
from relev.analysis.unbalance_response import figure2_cases, unbalance_response
from relev.command import emit, out_dir
from relev.defaults import CAMPBELL_MAX_SPEED_RAD_S, REDUCE_CUTOFF_RAD_S
from relev.model.output import write_json
from relev.model.progress import log
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor


def run_rig(rig: str | None) -> dict[str, Any]:
    """The resolved rig (SI units) and its FE mesh; writes nothing."""
    r = load_rig(rig)
    rotor = build_rotor(r)
    d = r.to_dict()
    d["mesh"] = {
        "node_positions_m": rotor.nodes_m,
        "n_nodes": len(rotor.nodes_m),
        "n_dof": rotor.n_dof,
        "station_nodes": rotor.station_nodes,
        "fe_translational_mass_kg": rotor.translational_mass_kg(),
    }
    return d


def cmd_rig(args: argparse.Namespace) -> dict[str, Any]:
    d = run_rig(args.rig)
    emit(args.json, d, lambda: rig_text(d))
    return d


def rig_text(d: dict[str, Any]) -> str:
    lines = [f"rig {d['name']} ({d['file']}, hash {d['rig_hash']})", d["description"], ""]
    lines.append(f"assembly mass {d['assembly_mass_kg']:.3f} kg (stated {d['stated_assembly_mass_kg']} kg)")
    for b in d["lumped_bodies"]:
        lines.append(f"  {b['name']:<14} {b['kind']:<10} z={b['position_m']:.3f} m  m={b['mass_kg']:.3f} kg")
    for kind in ("amb", "tdb"):
        for s in d[kind]["stations"]:
            lines.append(f"  {kind.upper()}-{s['name']} z={s['position_m']:.3f} m")
    lines.append(f"mesh: {d['mesh']['n_nodes']} nodes, {d['mesh']['n_dof']} DOF")
    lines.append("assumed values:")
    lines += [f"  {k}: {v}" for k, v in d["assumptions"].items()]
    return "\n".join(lines)


def run_amb_design(rig: str | None) -> dict[str, Any]:
    """The gains designed from the rig targets, and as TOML; writes nothing."""
    g = design_controller(load_rig(rig))
    return {"designed_gains": g.__dict__, "toml": gains_toml(g)}


def run_amb(rig: str | None, out: str | Path, *, pdf: bool = False) -> dict[str, Any]:
    """AMB loop: gains, equivalent coefficients, margins, sensitivity, stability (``out/amb.json`` and figures)."""
    r = load_rig(rig)
    o = out_dir(out)
    rotor = build_rotor(r)
    log("amb: margins, sensitivities and closed-loop eigenvalues over 0-3000 rad/s ...")
    res = analyse_amb_loop(r, rotor)
    d = res.to_dict()
    d["figures"] = [str(p) for p in res.plot(o, pdf)]
    write_json(o / "amb.json", d)
    return d


def cmd_amb(args: argparse.Namespace) -> dict[str, Any]:
    if args.design:
        d = run_amb_design(args.rig)
        emit(args.json, d, lambda: d["toml"])
        return d
    d = run_amb(args.rig, args.out, pdf=args.pdf)
    emit(args.json, d, lambda: amb_text(d))
    return d


def amb_text(d: dict[str, Any]) -> str:
    g, de = d["gains"], d["design"]
    lines = [
        f"gains: kp={g['proportional_a_m']:.5g} A/m ki={g['integral_a_m_s']:.5g} A/(m s) kd={g['derivative_a_s_m']:.5g} A s/m",
        f"at {de['frequency_rad_s']:g} rad/s: k_eq={de['k_eq_n_m']:.4g} N/m (target {de['target_stiffness_n_m']:.4g}), "
        f"c_eq={de['c_eq_n_s_m']:.4g} N s/m (target {de['target_damping_n_s_m']:.4g})",
    ]
    for a in d["axes"]:
        lines.append(
            f"axis {a['axis']} at {a['speed_rad_s']:g} rad/s: "
            f"GM +{a['gain_margin_db']:.1f}/-{a['gain_reduction_margin_db']:.1f} dB, "
            f"PM {a['phase_margin_deg']:.1f} deg, peak |S| {a['peak_sensitivity']:.2f} (zone {a['iso_zone']})"
        )
    lines.append(f"closed loop stable over the speed range: {d['closed_loop_stable']}")
    return "\n".join(lines)


def run_campbell(
    rig: str | None, out: str | Path, *, max_speed: float = CAMPBELL_MAX_SPEED_RAD_S, pdf: bool = False
) -> dict[str, Any]:
    """Campbell diagram and critical speeds up to ``max_speed`` rad/s (``out/campbell.json`` and figures)."""
    r = load_rig(rig)
    o = out_dir(out)
    rotor = build_rotor(r)
    speeds = np.linspace(0.0, max_speed, 61)
    log("campbell: tracking modes with k_me/c_me and with the designed loop ...")
    res = [
        campbell(closed_loop_over_speed(rotor, r, "equivalent"), rotor.nodes_m, speeds, label="k_me, c_me (paper)"),
        campbell(closed_loop_over_speed(rotor, r, "controller"), rotor.nodes_m, speeds, label="designed AMB loop"),
    ]
    figs = plot_campbell(res, o / "campbell", pdf)
    d = {
        "rig_hash": r.hash,
        "critical_speeds": [c.to_dict() for c in res[0].critical_speeds],
        "critical_speeds_designed_loop": [c.to_dict() for c in res[1].critical_speeds],
        "paper": {"first_flexural_rad_s": 840.0, "second_flexural_rad_s": 2200.0},
        "campbell": [x.to_dict() for x in res],
        "figures": [str(p) for p in figs],
    }
    write_json(o / "campbell.json", d)
    return d


def cmd_campbell(args: argparse.Namespace) -> dict[str, Any]:
    d = run_campbell(args.rig, args.out, max_speed=args.max_speed, pdf=args.pdf)
    emit(args.json, d, lambda: campbell_text(d))
    return d


def campbell_text(d: dict[str, Any]) -> str:
    lines = []
    for key in ("critical_speeds", "critical_speeds_designed_loop"):
        lines.append(key.replace("_", " ") + ":")
        for c in d[key]:
            lines.append(f"  {c['kind']} {c['index']} ({c['whirl']}): {c['speed_rad_s']:.1f} rad/s, log dec {c['log_dec']:.3f}")
    return "\n".join(lines)


def run_bode(rig: str | None, out: str | Path, *, bearing: str = "equivalent", pdf: bool = False) -> dict[str, Any]:
    """Steady unbalance response at the TDBs, the paper's Figure 2 (``out/figure2_<bearing>.json`` and figures)."""
    r = load_rig(rig)
    o = out_dir(out)
    rotor = build_rotor(r)
    speeds = np.linspace(1.0, 3000.0, 3000)
    res = unbalance_response(rotor, r, figure2_cases(r), speeds, bearing)
    d = res.to_dict()
    d["rig_hash"] = r.hash
    d["paper"] = {"band_above_clearance_rad_s": [740.0, 940.0], "case": "disk1-3"}
    d["figures"] = [str(p) for p in res.plot(o / f"figure2_{bearing}", pdf)]
    write_json(o / f"figure2_{bearing}.json", d)
    return d


def cmd_bode(args: argparse.Namespace) -> dict[str, Any]:
    d = run_bode(args.rig, args.out, bearing=args.bearing, pdf=args.pdf)
    emit(args.json, d, lambda: bode_text(d))
    return d


def bode_text(d: dict[str, Any]) -> str:
    lines = [f"unbalance response ({d['bearing']} AMB model), TDB clearance {d['tdb_clearance_m'] * 1e3:g} mm"]
    for case, sts in d["cases"].items():
        for st, v in sts.items():
            bands = ", ".join(f"{a:.0f}-{b:.0f}" for a, b in v["bands_above_clearance_rad_s"]) or "none"
            lines.append(
                f"  {case:<8} {st}: peak {v['peak_amplitude_m'] * 1e3:.3f} mm at {v['peak_speed_rad_s']:.0f} rad/s; "
                f"above clearance: {bands} rad/s"
            )
    lines.append(
        "  (the linear model, without contact: above the clearance the rotor would touch the TDBs; a peak of tens "
        "of mm marks a nearly undamped mode (on the Bath rig the second flexural), not an orbit the rig could run)"
    )
    return "\n".join(lines)


def run_reduce(rig: str | None, out: str | Path, *, cutoff: float = REDUCE_CUTOFF_RAD_S) -> dict[str, Any]:
    """Modal reduction at ``cutoff`` rad/s against the full model (``out/reduction.json``)."""
    r = load_rig(rig)
    o = out_dir(out)
    rotor = build_rotor(r)
    log("reduce: comparing reduced and full models ...")
    d = reduction_report(rotor, r, cutoff_rad_s=cutoff)
    d["rig_hash"] = r.hash
    write_json(o / "reduction.json", d)
    return d


def cmd_reduce(args: argparse.Namespace) -> dict[str, Any]:
    d = run_reduce(args.rig, args.out, cutoff=args.cutoff)
    emit(args.json, d, lambda: reduce_text(d))
    return d


def reduce_text(d: dict[str, Any]) -> str:
    return (
        f"reduced {d['full_dof']} -> {d['reduced_dof']} coordinates ({d['kept_modes']} modes + "
        f"{d['static_correction_vectors']} static); max frequency error below {d['band_rad_s']:g} rad/s: "
        f"{100 * d['frequency_error_max']:.3f} %; max unbalance-response error at the TDBs: "
        f"{100 * d['unbalance_response_error_max']:.2f} %"
    )
