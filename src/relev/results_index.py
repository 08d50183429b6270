"""The index of ``results/``: every committed figure with its numbers beside the paper's."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from relev.analysis.paper import paper
from relev.analysis.sweep.atlas import OUTCOMES as ATLAS_OUTCOMES
from relev.model.output import write_text
from relev.model.simulation.result import FINAL_WINDOW, RECOVERED_WINDOW_S


def _table_head(title: str, header: str, intro: list[str] | None = None) -> list[str]:
    """A section title, optional intro paragraphs and a Markdown table header."""
    lines = [title, ""]
    for par in intro or []:
        lines += [par, ""]
    n = header.count("|") - 1
    return [*lines, header, "|" + "---|" * n]


def _load(p: Path) -> dict[str, Any] | None:
    return json.loads(p.read_text()) if p.exists() else None


def _mm(x: float | None) -> str:
    return "-" if x is None else f"{x * 1e3:.3f} mm"


def _paper_ref(scenario: str, window: str, tdb: str, pv: dict[str, float]) -> str:
    """The paper's number for a window, where it gives one (the scenario file's ``[paper]`` table)."""
    if window == "before_disturbance" and "free_orbit_radius_m" in pv:
        largest = paper()["section_5"]["recovery"]["max_free_orbit_radius_7p5g_m"]
        return f"free orbit {_mm(pv['free_orbit_radius_m'])} (max {_mm(largest)})"
    if window == "rub" and "rub_force_n" in pv:
        return f"{pv['rub_force_n']:.0f} N, {_mm(pv['rub_radius_m'])}, overshoot {pv['overshoot_force_n']:.0f} N"
    if scenario == "fig5" and window == "after_tdb_a" and tdb == "B":
        return f"TDB-B {pv.get('tdb_b_force_after_a_n', 0):.0f} N"
    if scenario == "fig6" and window == "after_tdb_a" and tdb == "B":
        return f"TDB-B {pv.get('tdb_b_force_after_a_n', 0):.0f} N"
    if scenario == "fig6" and window == "after_strategy" and tdb == "B":
        return f"TDB-B {pv.get('tdb_b_force_after_b_n', 0):.0f} N, {_mm(pv.get('tdb_b_radius_after_b_m'))}"
    if scenario == "fig7" and window == "sync_on":
        return {"A": f"radius {_mm(pv.get('tdb_a_radius_with_sync_m'))}", "B": f"{pv.get('tdb_b_force_with_sync_n', 0):.0f} N"}[
            tdb
        ]
    if window == "after_strategy":
        return "contact-free" if scenario in ("fig5", "fig7") else "full rub"
    return ""


def _ensemble_cell(e: dict[str, Any] | None) -> str:
    if e is None:
        return "not run"
    shares = ", ".join(f"{k} {100 * v:.0f} %" for k, v in e["shares"].items())
    return f"{'**fragile**' if e['fragile'] else 'robust'} ({e['runs']} runs): {shares}"


def _schedule_cell(b: dict[str, Any] | None) -> str:
    if b is None:
        return "none"
    return f"{b['label']}: {b['peak_contact_force_N']:.0f} N, last contact {b['last_contact_s'] * 1e3:.1f} ms"


def _orbit_lines(root: Path) -> list[str]:
    """The periodic-orbit map's folds and grazing, its validation table and the sensitivity table."""
    om = _load(root / "orbits" / "orbits.json")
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
        lines += _table_head(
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
                f"| {r['speed_rad_s']:.0f} | {r['mass_kg'] * 1e3:g} | {r['branch']} | {_mm(r['orbit_radius_m'])} / "
                f"{_mm(r['simulation_radius_m'])} | {force} | {floquet} | "
                f"{'yes' if r['simulation_periodic'] else 'no'} | {on_force} | {stays} |"
            )
        lines.append("")
    sens = _load(root / "orbits" / "sensitivity.json")
    if sens:
        lines += ["## The rub fold against unstated parameters (`orbits/sensitivity.png`)", "", *sens["table"], ""]
    return lines


def write_index(root: Path) -> Path:
    lines = [
        "# relev results",
        "",
        "Regenerated by `relev results` (default rig `model/rigs/bath.toml`). Numbers below are read from",
        "the JSON summaries beside each figure; the paper's values are from `analysis/paper.toml` (by section)",
        "and the `[paper]` table of each scenario file. What they mean, and where relev differs from the paper",
        "and why: `docs/findings.md`.",
        "",
    ]
    ref = paper()
    camp = _load(root / "campbell" / "campbell.json")
    if camp:
        lines += _table_head(
            "## Critical speeds (`campbell/campbell.png`)", "| mode | relev, k_me/c_me | relev, designed loop | paper |"
        )
        fig2_ref = ref["section_5"]["figure_2"]
        paper_speeds = {
            ("flexural", 1): f"{fig2_ref['first_flexural_critical_rad_s']:.0f}",
            ("flexural", 2): f"{fig2_ref['second_flexural_critical_rad_s']:.0f}",
        }
        loop = {(c["kind"], c["index"]): c for c in camp["critical_speeds_designed_loop"]}
        for c in camp["critical_speeds"]:
            k = (c["kind"], c["index"])
            lp = loop.get(k)
            lines.append(
                f"| {c['kind']} {c['index']} | {c['speed_rad_s']:.0f} rad/s (log dec {c['log_dec']:.2f}) | "
                f"{lp['speed_rad_s']:.0f} rad/s (log dec {lp['log_dec']:.2f}) | "
                f"{paper_speeds.get(k, 'well damped' if c['kind'] == 'rigid' else '-')} |"
                if lp
                else f"| {c['kind']} {c['index']} | {c['speed_rad_s']:.0f} rad/s | - | {paper_speeds.get(k, '-')} |"
            )
        lines.append("")
    fig2 = _load(root / "figure2" / "figure2_equivalent.json")
    if fig2:
        lines += _table_head(
            "## Figure 2: unbalance response at the TDBs (`figure2/figure2_equivalent.png`)",
            "| case | TDB | peak | above 0.4 mm (rad/s) |",
        )
        for case, sts in fig2["cases"].items():
            for st, v in sts.items():
                bands = ", ".join(f"{a:.0f}-{b:.0f}" for a, b in v["bands_above_clearance_rad_s"]) or "none"
                lines.append(f"| {case} | {st} | {_mm(v['peak_amplitude_m'])} at {v['peak_speed_rad_s']:.0f} rad/s | {bands} |")
        lo, hi = ref["section_5"]["figure_2"]["band_above_clearance_rad_s"]
        band = f"between about {lo:.0f} and {hi:.0f} rad/s"
        lines += ["", f"Paper: with three unbalanced disks the response exceeds 0.4 mm {band}.", ""]
    amb = _load(root / "amb" / "amb.json")
    if amb:
        de = amb["design"]
        lines += [
            "## AMB loop (`amb/amb_bode.png`, `amb/amb_sensitivity.png`, `amb/amb_nyquist.png`, `amb/amb_equivalent.png`)",
            "",
            f"At {de['frequency_rad_s']:g} rad/s: k_eq = {de['k_eq_n_m']:.4g} N/m "
            f"(paper k_me {ref['section_4']['amb_equivalent_stiffness_n_m']:g}), "
            f"c_eq = {de['c_eq_n_s_m']:.4g} N s/m (paper c_me {ref['section_4']['amb_equivalent_damping_n_s_m']:g}). "
            "Worst peak sensitivity "
            f"{amb['worst_peak_sensitivity']:.2f} (ISO 14839-3 zone {amb['worst_iso_zone']}); closed loop stable over "
            f"0-3000 rad/s: {amb['closed_loop_stable']}.",
            "",
        ]
    red = _load(root / "reduction" / "reduction.json")
    if red:
        lines += [
            "## Modal reduction (`reduction/reduction.json`)",
            "",
            f"{red['full_dof']} -> {red['reduced_dof']} coordinates ({red['kept_modes']} modes below "
            f"{red['cutoff_rad_s']:g} rad/s + {red['static_correction_vectors']} static correction vectors). Largest "
            f"frequency error below {red['band_rad_s']:g} rad/s (free and TDB-engaged): "
            f"{100 * red['frequency_error_max']:.3f} %. "
            f"Largest unbalance-response error at the TDBs over 0-3000 rad/s: {100 * red['unbalance_response_error_max']:.2f} %.",
            "",
        ]
    scen = sorted((root / "scenarios").glob("*_summary.json")) if (root / "scenarios").exists() else []
    if scen:
        lines += _table_head(
            "## Scenarios (`scenarios/figN.png`)",
            "| scenario | case | paper | relev | ensemble (runs perturbed at rounding level) "
            "| TDB-A peak / final mean | TDB-B peak / final mean |",
        )
        for p in scen:
            s = json.loads(p.read_text())
            cells = []
            for name in ("A", "B"):
                v = s["tdb"].get(name)
                cells.append(
                    "-"
                    if v is None
                    else f"{v['peak_contact_force_N']:.0f} N / {v['windows'][FINAL_WINDOW]['mean_contact_force_N']:.0f} N"
                )
            lines.append(
                f"| {s['scenario']} | {s['description']} | {s['paper_outcome']} | {s['observed_outcome']} "
                f"| {_ensemble_cell(s.get('ensemble'))} | {cells[0]} | {cells[1]} |"
            )
        lines.append("")
    if scen:
        lines += _table_head(
            "### Magnitudes beside the paper's", "| scenario | window | TDB | mean contact force | max rotor radius | paper |"
        )
        for p in scen:
            s = json.loads(p.read_text())
            pv = s.get("paper_values", {})
            for w in ("before_disturbance", "rub", "after_tdb_a", "sync_on", "after_strategy", "band"):
                for name, v in s["tdb"].items():
                    x = v["windows"].get(w)
                    if x is None:
                        continue
                    ref = _paper_ref(s["scenario"], w, name, pv)
                    lines.append(
                        f"| {s['scenario']} | {w} [{x['t0_s']:g}, {x['t1_s']:g}] s | {name} | "
                        f"{x['mean_contact_force_N']:.0f} N | {_mm(x['max_rotor_radius_m'])} | {ref} |"
                    )
        lines.append("")
    cmap = _load(root / "coexistence" / "coexistence.json")
    if cmap:
        lines += ["## Co-existence map (`coexistence/coexistence.png`)", "", "```", *cmap["map"], "```", ""]
    lines += _orbit_lines(root)
    recs = sorted((root / "recovery").glob("*/summary.json")) if (root / "recovery").exists() else []
    if recs:
        lines += _table_head(
            "## Optimal recovery (`recovery/<case>/recovery.png`)",
            "| case | inputs | OCP (iterations per stage, solve time) | predicted peak | replay on the OCP's rotor: peak "
            "| replay: free at end / peak / "
            "contact-free after | prediction agreement | together | staggered | staggered + sync |",
        )
        for p in recs:
            r = json.loads(p.read_text())
            o = r["ocp"]
            ocp_cell = f"{'converged' if o['success'] else o['status']}, {o['iterations_per_stage']}, {o['solve_time_s']:.0f} s"
            rep = r.get("replay")
            if rep:
                t = rep["time_to_contact_free_s"]
                rep_cell = f"{rep['contact_free_at_end']} / {rep['peak_contact_force_N']:.0f} N / " + (
                    f"{t * 1e3:.1f} ms" if t is not None else "-"
                )
                ratio = rep["peak_vs_predicted"]
                dend = rep["contact_end_difference_revolutions"]
                agree = (f"peak x{ratio:.2f}, end {dend:.1f} rev" if ratio is not None and dend is not None else "-") + (
                    " (agrees)" if rep["agrees_with_prediction"] else ""
                )
            else:
                rep_cell, agree = "not exported", "-"
            own = r.get("replay_ocp_rotor")
            own_cell = f"{own['peak_contact_force_N']:.0f} N ({own['rotor_dof']} dof)" if own else "-"
            st = r["strategies"]

            def cell(name: str, st: dict = st) -> str:
                v = st.get(name)
                return "-" if v is None else f"{'free' if v['contact_free_at_end'] else 'rub'}, {v['peak_contact_force_N']:.0f} N"

            lines.append(
                f"| {r['case']} ({r['paper_label']}) | {r['inputs']} | {ocp_cell} | {o['predicted_peak_contact_force_N']:.0f} N "
                f"| {own_cell} | {rep_cell} | {agree} | "
                + " | ".join(cell(n) for n in ("tdb_together", "tdb_staggered", "tdb_staggered_amb_sync"))
                + " |"
            )
        for p in sorted((root / "recovery").glob("*_nothing_to_recover.json")):
            r = json.loads(p.read_text())
            lines.append(f"\n{r['case']}: {r['message']}")
        lines.append("")
    rreps = sorted((root / "reduction_replay").glob("*/summary.json")) if (root / "reduction_replay").exists() else []
    if rreps:
        first = json.loads(rreps[0].read_text())
        cuts = [r["cutoff_rad_s"] for r in first["reduced"]]
        lines += _table_head(
            "## Reduced rotor in the replays (`reduction_replay/<case>/reduction_replay.png`)",
            "| case | OCP cutoff | full FE rotor | " + " | ".join(f"{c:g} rad/s" for c in cuts) + " |",
            [
                "Each exported recovery trajectory replayed from its case's OCP start on the FE rotor and on rotors "
                "reduced at each cutoff (modes below it plus static corrections at the AMB and TDB stations), "
                "everything else the simulator's. Cells: peak contact force at TDB-A / TDB-B."
            ],
        )
        for p in rreps:
            r = json.loads(p.read_text())

            def peaks(row: dict) -> str:
                return " / ".join(f"{v['peak_contact_force_N']:.0f} N" for v in row["tdbs"].values())

            cells = " | ".join(f"{peaks(row)} ({row['rotor_dof']} dof)" for row in r["reduced"])
            lines.append(f"| {r['case']} | {r['ocp_cutoff_rad_s']:g} rad/s | {peaks(r['full'])} | {cells} |")
        lines.append("")
    scheds = sorted((root / "schedules").glob("*/summary.json")) if (root / "schedules").exists() else []
    if scheds:
        lines += _table_head(
            "## TDB-only schedules (`schedules/<case>/schedules.png`, `schedules/<case>/stroke_scan.png`)",
            "| case | rubbing at the OCP start | recovered per family (stroke 0.1 mm) | lowest-peak recovery "
            "| fastest stroke recovery (`fastest_stroke_recovery.npz`) | follow with every TDB, by stroke |",
            [
                "From each case's OCP start: follow = the paper's law for 1-100 revolutions, then off; stroke = the "
                "pistons on a synchronous circle of the whole stroke at a phase offset from the rotor, held 3-30 "
                "revolutions, then ramped to zero over 0-50. Recovered: no contact over the final "
                f"{RECOVERED_WINDOW_S:g} s, which start after the inputs have ended."
            ],
        )
        for p in scheds:
            r = json.loads(p.read_text())
            fam = ", ".join(
                f"{f['kind']} {'+'.join(f['tdbs'])} {f['recovered']}/{f['schedules']}" for f in r["schedules"]["by_family"]
            )
            best = _schedule_cell(r["schedules"]["lowest_peak_recovered"])
            fastest = _schedule_cell(r["schedules"]["fastest_stroke_recovery"])
            n_tdb = max(len(f["tdbs"]) for f in r["stroke_scan"]["by_family"])
            scan = ", ".join(
                f"{f['stroke_m'] * 1e3:g} mm {f['recovered']}/{f['schedules']}"
                for f in r["stroke_scan"]["by_family"]
                if len(f["tdbs"]) == n_tdb
            )
            lines.append(f"| {r['case']} | {', '.join(r['rubbing_at_start'])} | {fam} | {best} | {fastest} | {scan} |")
        lines.append("")
    atlas = _load(root / "atlas" / "atlas_summary.json")
    if atlas:
        a = atlas["atlas"]
        lines += _table_head(
            "## Recoverability atlas (`atlas/atlas.png`, table `atlas/atlas.csv`, SPEC `analysis/sweep_specs/atlas.toml`)",
            "| strategy | " + " | ".join(ATLAS_OUTCOMES) + " | recovered only by it |",
            [f"{atlas['n_points']} points x {len(a['strategies'])} strategies. Rows per strategy and outcome:"],
        )
        for st in a["strategies"]:
            c = a["outcome_counts"][st]
            lines.append(
                f"| {st} | " + " | ".join(str(c.get(o, 0)) for o in ATLAS_OUTCOMES) + f" | {a['recovered_only_by'][st]} |"
            )
        lines.append("")
    robs = sorted((root / "robustness").glob("robustness_*.json")) if (root / "robustness").exists() else []
    if robs:
        lines += _table_head(
            "## Robustness of the recovery strategies (`robustness/robustness_<case>.png`)",
            "| case | samples in rub / drawn | release-and-hold | optimal (open-loop) | keyphasor-triggered "
            "| re-planned (closed loop) | together | staggered | staggered + sync |",
            [
                "Unbalance x U(0.8, 1.2) and +-30 deg per disk, start within one revolution, friction 0.1-0.2, "
                "AMB force coefficient x U(0.95, 1.05), TDB support stiffness x U(0.7, 1.3), 1 um rms sensor noise. "
                f"Success: no contact over the final {RECOVERED_WINDOW_S:g} s (release-and-hold: the {RECOVERED_WINDOW_S:g} s "
                "after it stops). Rates with their 95 % Wilson interval and the median peak contact force; "
                "the re-planned arm runs on the first samples only (its n is given). The release-and-hold "
                "strategy was tuned on samples of another seed (the summary's design_seed)."
            ],
        )
        replan_lines: list[str] = []
        margin_lines: list[str] = []
        alone: list[str] = []
        for p in robs:
            r = json.loads(p.read_text())
            st = r["strategies"]
            if not r.get("every_perturbation", True):
                rh, best = st["release_and_hold"], st["tdb_staggered_amb_sync"]
                bands = r.get("by_free_orbit_margin") or {}
                by_band = " / ".join(
                    f"{v['release_and_hold']['successes']} of {v['release_and_hold']['samples_in_rub']}" for v in bands.values()
                )
                alone.append(
                    f"| {r['case']} | {', '.join(r['perturbed'])} | {rh['samples_in_rub']} / {r['samples']} | "
                    f"{100 * rh['success_rate']:.0f} % [{100 * rh['ci95'][0]:.0f}, {100 * rh['ci95'][1]:.0f}] | "
                    f"{by_band or 'not recorded'} | "
                    f"{100 * best['success_rate']:.0f} % [{100 * best['ci95'][0]:.0f}, {100 * best['ci95'][1]:.0f}] |"
                )
                continue

            def rate(name: str, st: dict = st) -> str:
                if name not in st:
                    return "not run"
                v = st[name]
                lo, hi = v["ci95"]
                peak = v["median_peak_contact_force_N"] / 1e3
                n = v["samples_in_rub"]
                return f"{100 * v['success_rate']:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}] (n={n}), {peak:.1f} kN"

            n_rub = st["tdb_together"]["samples_in_rub"]
            lines.append(
                f"| {r['case']} | {n_rub} / {r['samples']} | {rate('release_and_hold')} | {rate('optimal')} | "
                f"{rate('optimal_keyphasor')} | {rate('optimal_replanned')} | {rate('tdb_together')} | "
                f"{rate('tdb_staggered')} | {rate('tdb_staggered_amb_sync')} |"
            )
            for band, rates in (r.get("by_free_orbit_margin") or {}).items():
                rh, best = rates["release_and_hold"], rates["tdb_staggered_amb_sync"]
                margin_lines.append(
                    f"| {r['case']} | {band} | {rh['successes']} / {rh['samples_in_rub']} | "
                    f"{best['successes']} / {best['samples_in_rub']} |"
                )
            rp = r.get("replanned")
            if rp:
                paired = ", ".join(f"{k} {v['successes']}/{v['samples_in_rub']}" for k, v in rp["paired_rates"].items())
                replan_lines.append(
                    f"- {r['case']}: {rp['converged']} of {rp['samples']} re-plans converged "
                    f"(median {rp['median_solve_time_s']:.0f} s per solve). On those samples: {paired}."
                )
        lines += ["", *replan_lines] if replan_lines else []
        if margin_lines:
            lines += ["", "By the sample's contact-free orbit (harmonic balance of its plant and unbalance without contact):"]
            lines += ["its largest radius over the TDB clearance; 'none': no contact-free orbit, or an unstable one.", ""]
            lines += ["| case | contact-free orbit radius / clearance | release-and-hold | staggered + sync |"]
            lines += ["|---|---|---|---|"]
            lines += margin_lines
        if alone:
            lines += ["", "Each perturbation taken alone (the others nominal):", ""]
            lines += [
                "| case | perturbed | samples in rub / drawn | release-and-hold | release-and-hold by contact-free orbit band "
                "(below 0.90 / 0.90 to 0.95 / 0.95 or more, or none) | staggered + sync |"
            ]
            lines += ["|---|---|---|---|---|---|"]
            lines += alone
        lines.append("")
    return write_text(root / "README.md", "\n".join(lines) + "\n")
