"""Pieces of the results index (:mod:`relev.results_index`): table heads and cells, and the
periodic-orbit section."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from relev.analysis.paper import paper


def table_head(title: str, header: str, intro: list[str] | None = None) -> list[str]:
    """A section title, optional intro paragraphs and a Markdown table header."""
    lines = [title, ""]
    for par in intro or []:
        lines += [par, ""]
    n = header.count("|") - 1
    return [*lines, header, "|" + "---|" * n]


def load(p: Path) -> dict[str, Any] | None:
    return json.loads(p.read_text()) if p.exists() else None


def mm(x: float | None) -> str:
    return "-" if x is None else f"{x * 1e3:.3f} mm"


def paper_ref(scenario: str, window: str, tdb: str, pv: dict[str, float]) -> str:
    """The paper's number for a window, where it gives one (the scenario file's ``[paper]`` table)."""
    if window == "before_disturbance" and "free_orbit_radius_m" in pv:
        largest = paper()["section_5"]["recovery"]["max_free_orbit_radius_7p5g_m"]
        return f"free orbit {mm(pv['free_orbit_radius_m'])} (max {mm(largest)})"
    if window == "rub" and "rub_force_n" in pv:
        return f"{pv['rub_force_n']:.0f} N, {mm(pv['rub_radius_m'])}, overshoot {pv['overshoot_force_n']:.0f} N"
    if scenario == "fig5" and window == "after_tdb_a" and tdb == "B":
        return f"TDB-B {pv.get('tdb_b_force_after_a_n', 0):.0f} N"
    if scenario == "fig6" and window == "after_tdb_a" and tdb == "B":
        return f"TDB-B {pv.get('tdb_b_force_after_a_n', 0):.0f} N"
    if scenario == "fig6" and window == "after_strategy" and tdb == "B":
        return f"TDB-B {pv.get('tdb_b_force_after_b_n', 0):.0f} N, {mm(pv.get('tdb_b_radius_after_b_m'))}"
    if scenario == "fig7" and window == "sync_on":
        return {"A": f"radius {mm(pv.get('tdb_a_radius_with_sync_m'))}", "B": f"{pv.get('tdb_b_force_with_sync_n', 0):.0f} N"}[
            tdb
        ]
    if window == "after_strategy":
        return "contact-free" if scenario in ("fig5", "fig7") else "full rub"
    return ""


def ensemble_cell(e: dict[str, Any] | None) -> str:
    if e is None:
        return "not run"
    shares = ", ".join(f"{k} {100 * v:.0f} %" for k, v in e["shares"].items())
    return f"{'**fragile**' if e['fragile'] else 'robust'} ({e['runs']} runs): {shares}"


def schedule_cell(b: dict[str, Any] | None) -> str:
    if b is None:
        return "none"
    return f"{b['label']}: {b['peak_contact_force_N']:.0f} N, last contact {b['last_contact_s'] * 1e3:.1f} ms"


def orbit_lines(root: Path) -> list[str]:
    """The periodic-orbit map's folds and grazing, its validation table and the sensitivity table."""
    om = load(root / "orbits" / "orbits.json")
    lines: list[str] = []
    if om:
        lines += ["## Periodic orbits (`orbits/orbits.png`)", "", "```", *om["map"], "```", ""]
        cells = [
            (w, f, g)
            for w, f, g in zip(om["speeds_rad_s"], om["min_rub_mass_kg"], om["grazing_mass_kg"])
            if round(w) % 100 in (0, 40)
        ]
        lines += [
            "| rad/s | " + " | ".join(f"{w:.0f}" for w, _, _ in cells) + " |",
            "|---|" + "---|" * len(cells),
            "| rub fold (g per disk) | " + " | ".join("-" if f is None else f"{f * 1e3:.1f}" for _, f, _ in cells) + " |",
            "| grazing (g per disk) | " + " | ".join("-" if g is None else f"{g * 1e3:.1f}" for _, _, g in cells) + " |",
            "",
        ]
    rows = (om or {}).get("validation", [])
    if rows:
        lines += table_head(
            "### Orbits against the simulator",
            "| rad/s | g per disk | branch | radius: orbit / run | mean force: orbit / run | Floquet | run periodic "
            "| started on the orbit: force error, 1st rev. | stays on it (growth per rev.) |",
        )
        for r in rows:
            force = f"{r['orbit_mean_force_N']:.0f} / {r['simulation_mean_force_N']:.0f} N" if r["branch"] == "rub" else "-"
            # an orbit that did not converge has no multipliers
            floquet = "-" if r["max_multiplier"] is None else f"{r['max_multiplier']:.3f} ({r['critical_kind']})"
            on_force = "-" if r.get("on_orbit_force_error") is None else f"{100 * r['on_orbit_force_error']:.2f} %"
            growth = r.get("departure_growth_per_revolution")
            stays = "yes" if r.get("stays_on_orbit") else "no" + ("" if growth is None else f" ({growth:.3f})")
            lines.append(
                f"| {r['speed_rad_s']:.0f} | {r['mass_kg'] * 1e3:g} | {r['branch']} | {mm(r['orbit_radius_m'])} / "
                f"{mm(r['simulation_radius_m'])} | {force} | {floquet} | "
                f"{'yes' if r['simulation_periodic'] else 'no'} | {on_force} | {stays} |"
            )
        lines.append("")
    sens = load(root / "orbits" / "sensitivity.json")
    if sens:
        lines += ["## The rub fold against unstated parameters (`orbits/sensitivity.png`)", "", *sens["table"], ""]
    return lines
