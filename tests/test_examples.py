"""The tutorial scripts in ``examples/``, each run with ``--quick``: the files it
writes (under its ``--out`` only), and the status of its solves and replays."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from relev.analysis.strategies import PAPER_STRATEGIES
from relev.analysis.sweep.spec import load_spec
from relev.analysis.sweep.table import read_table
from relev.model.simulation.rub import OUTCOMES
from relev.model.timeseries import TimeSeries
from relev.model.trajectory import InputTrajectory
from relev.ocp.case import load_case

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
RECOVERY_SCRIPTS = sorted(p.stem for p in EXAMPLES.glob("recover_*.py") if p.stem != "recover_case")


def run(script: str, tmp_path: Path, *args: str) -> tuple[dict[str, Any], str, Path]:
    """Run ``examples/<script>.py --quick`` from an empty folder; its summary, stdout and output folder."""
    cwd, out = tmp_path / "cwd", tmp_path / "out"
    cwd.mkdir()
    r = subprocess.run(
        [sys.executable, str(EXAMPLES / f"{script}.py"), "--quick", "--out", str(out), *args],
        capture_output=True,
        text=True,
        cwd=cwd,
    )
    assert r.returncode == 0, r.stderr[-4000:]
    assert list(cwd.iterdir()) == [], "a script wrote outside its --out folder"
    return json.loads((out / "summary.json").read_text()), r.stdout, out


def names(out: Path, pattern: str = "*") -> list[str]:
    return sorted(p.name for p in out.glob(pattern))


def test_every_case_file_has_a_script_and_every_script_is_tested():
    cases = sorted(p.stem for p in (ROOT / "ocp" / "cases").glob("*.toml"))
    assert [f"recover_{c}" for c in cases] == RECOVERY_SCRIPTS
    tested = {
        "amb_loop_and_campbell",
        "bode_figure2",
        "replay_trajectory",
        "sweep_on_dask",
        "feedback_strategy",
        "recover_case",
        *RECOVERY_SCRIPTS,
    }
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


def test_amb_loop_and_campbell(tmp_path):
    s, stdout, out = run("amb_loop_and_campbell", tmp_path)
    figures = ["amb_bode.png", "amb_equivalent.png", "amb_nyquist.png", "amb_sensitivity.png", "campbell.png"]
    assert names(out, "*.png") == figures and sorted(Path(f).name for f in s["figures"]) == figures
    assert s["designed_vs_stored_gain_error"] < 1e-6  # the rig file's gains are the design's
    assert s["stable_at_840_rad_s"] and s["stable_over_speed"]
    assert {a["axis"] for a in s["axes"]} == {"A+45", "A-45", "B+45", "B-45"}
    for label, crit in s["critical_speeds"].items():
        flexural = [c["speed_rad_s"] for c in crit if c["kind"] == "flexural"]
        assert flexural and flexural[0] == pytest.approx(840.0, rel=0.05), (label, crit)  # the paper's first flexural
        assert label in stdout


def test_bode_figure2(tmp_path):
    s, stdout, out = run("bode_figure2", tmp_path)
    assert names(out, "*.png") == ["bode_tdb_A.png", "figure2.png"]
    assert set(s["cases"]) == {"disk1", "disk1-2", "disk1-3"} and s["bearing"] == "equivalent"
    band = s["cases"]["disk1-3"]["tdb_A"]["bands_above_clearance_rad_s"]
    # all three disks in phase: above the clearance about the first flexural (the paper: 740-940 rad/s)
    assert any(a < 840.0 < b for a, b in band), band
    assert stdout.count("above the clearance") == 6


def test_feedback_strategy(tmp_path):
    s, stdout, out = run("feedback_strategy", tmp_path)
    assert names(out) == ["summary.json"] and s["noise_m_rms"] == 1e-6
    runs = s["runs"]
    assert set(runs) == {"paper law in the kernel", "paper law at 20 kHz", "follow the touching TDB"}
    assert all(r["status"] == "complete" for r in runs.values())
    # the sampled law is the kernel's law within the first-impact step-size tolerance
    kernel, sampled = runs["paper law in the kernel"], runs["paper law at 20 kHz"]
    assert sampled["peak_contact_force_N"] == pytest.approx(kernel["peak_contact_force_N"], rel=0.023)
    assert stdout.count("peak contact force") == 3


def test_replay_trajectory_reproduces_the_committed_replay(rig, tmp_path):
    s, stdout, out = run("replay_trajectory", tmp_path)
    assert names(out) == ["contact_forces.png", "replay.npz", "summary.json"]
    rep = s["runs"]["trajectory"]
    assert list(s["runs"]) == ["trajectory"] and rep["status"] == "complete"
    committed = json.loads((ROOT / "results/recovery/m22g/summary.json").read_text())["replay"]
    assert rep["outcome"] == committed["outcome"]
    assert rep["peak_contact_force_N"] == pytest.approx(committed["peak_contact_force_N"], rel=0.02)
    case = load_case(s["case"], rig)
    t = TimeSeries.read(out / "replay.npz").channels["time_s"]
    end = case.ocp_start_s + case.horizon_s + case.replay_extra_s
    assert t[0] == pytest.approx(case.ocp_start_s, abs=1e-3) and t[-1] == pytest.approx(end, abs=1e-3)
    assert f"trajectory: {rep['outcome']}" in stdout


def test_sweep_on_dask_stores_every_point_and_resumes(rig, tmp_path):
    s, stdout, out = run("sweep_on_dask", tmp_path, "--workers", "2")
    assert f"{len(s['first_run']['computed_points'])} computed" in stdout
    spec = load_spec("tiny", rig)
    rows = read_table(out / "tiny.csv")
    assert len(rows) == len(spec.points) * len(spec.run.strategies)
    assert s["first_run"]["n_computed"] == len(spec.points) and s["first_run"]["failed_points"] == 0
    assert s["second_run_computed"] == 0  # resumed: every point already stored
    assert (out / "tiny.png").exists()
    for strategy, counts in s["atlas"]["outcome_counts"].items():
        assert sum(counts.values()) == len(spec.points), strategy


def check_recovery(s: dict[str, Any], stdout: str, out: Path, rig: Any) -> None:
    """What every solved recovery writes: the figure, the summary, the paper's
    strategies; a trajectory and its replays only after a converged solve."""
    o = s["ocp"]
    assert (out / "recovery.png").exists()
    assert list(s["strategies"]) == list(PAPER_STRATEGIES)
    for r in [*s["strategies"].values(), s.get("replay"), s.get("replay_ocp_rotor")]:
        assert r is None or (r["outcome"] in OUTCOMES and r["status"] == "complete"), r
    exported = names(out, "optimal_inputs.*")
    if o["success"]:
        assert exported == ["optimal_inputs.csv", "optimal_inputs.mat", "optimal_inputs.npz"]
        tr = InputTrajectory.read(out / "optimal_inputs.npz", rig)
        assert tr.metadata["case"] == s["case"] and tr.metadata["solver_status"] == o["status"]
        assert tr.metadata["time_origin_s"] == pytest.approx(s["ocp_start_s"])
        assert np.all(np.diff(tr.times_s) > 0) and tr.times_s[-1] == pytest.approx(s["horizon_s"])
        assert "replay" in s and "replay_ocp_rotor" in s and "(converged)" in stdout
    else:
        assert exported == [] and "replay" not in s and "NOT converged, nothing exported" in stdout


@pytest.mark.slow
def test_recover_m22g_quick_converges_and_is_exported_and_replayed(rig, tmp_path):
    s, stdout, out = run("recover_m22g", tmp_path)
    assert s["ocp"]["success"], s["ocp"]["stages"][-1]
    assert s["ocp"]["intervals"] == 36 and s["horizon_s"] == pytest.approx(3 * s["revolution_s"])
    check_recovery(s, stdout, out, rig)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["m22g_tdb", "m24g", "m24g_tdb", "m13p5g"])
def test_recover_smoke_runs_report_what_they_reach(case, rig, tmp_path):
    s, stdout, out = run(f"recover_{case}", tmp_path)
    assert s["case"] == case and s["inputs"] == load_case(case, rig).inputs
    assert s["ocp"]["intervals"] == 24 and max(s["ocp"]["iterations_per_stage"]) <= 10
    check_recovery(s, stdout, out, rig)


@pytest.mark.slow
def test_recover_m24g_tdb_long_starts_warm_from_a_schedule(rig, tmp_path):
    s, stdout, out = run("recover_m24g_tdb_long", tmp_path)
    if s.get("warm_start", "") is None:
        # few schedules free this rotor, and which ones moves with the rounding: without one, no solve
        assert names(out) == ["summary.json"] and "none of the 48 TDB schedules frees the rotor" in stdout
        return
    guess = out / "fastest_stroke_recovery.npz"
    assert s["initial_guess"] == str(guess) and "the warm start: stroke" in stdout
    assert InputTrajectory.read(guess, rig).metadata["time_origin_s"] == pytest.approx(s["ocp_start_s"])
    # a warm start is one homotopy from sigma = 1e-2 with every terminal condition in place
    assert s["ocp"]["stages"][0]["sigma"] == pytest.approx(1e-2)
    check_recovery(s, stdout, out, rig)


@pytest.mark.parametrize("case", ["p7p5g", "p10g"])
def test_the_papers_own_unbalances_have_nothing_to_recover(case, tmp_path):
    s, stdout, out = run(f"recover_{case}", tmp_path)
    assert s == {"case": case, "nothing_to_recover": True, "blow": s["blow"]}
    assert names(out) == ["summary.json"] and "nothing to recover" in stdout
    # the blow reaches the TDBs, and the rotor is contact-free again by itself
    assert s["blow"]["peak_contact_force_N"] > 0.0 and s["blow"]["outcome"] == "recovered"
