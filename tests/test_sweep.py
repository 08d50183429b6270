"""Sweeps on Dask: SPEC checking, failed points, resume after a kill, determinism, atlas."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from relev.analysis.sweep.point import evaluate
from relev.analysis.sweep.spec import SWEEP_DIR, load_spec
from relev.analysis.sweep.table import read_table, write_table

TINY = SWEEP_DIR / "tiny.toml"


def relev(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "relev.cli", *args], capture_output=True, text=True, **kw)


def test_spec_expands_to_a_deterministic_grid(rig):
    a, b = load_spec(TINY, rig), load_spec(TINY, rig)
    assert len(a.points) == 16
    assert [p.key for p in a.points] == [p.key for p in b.points]
    assert len({p.key for p in a.points}) == 16
    # mass outermost, speed inner
    assert a.points[0].mass_kg == a.points[3].mass_kg and a.points[0].speed_rad_s < a.points[1].speed_rad_s


def test_sampled_spec_is_seeded(tmp_path, rig):
    p = tmp_path / "s.toml"
    p.write_text(TINY.read_text() + "\n[sample]\ncount = 7\nseed = 3\n")
    a, b = load_spec(p, rig), load_spec(p, rig)
    assert len(a.points) == 7 and [x.key for x in a.points] == [x.key for x in b.points]
    assert all(1100.0 <= x.speed_rad_s <= 1250.0 for x in a.points)


BAD = [
    ("unknown key", "settle_s = 0.06", "settle_s = 0.06\nsetle_s = 1.0", "run.setle_s: unknown key"),
    ("bad strategy", '"tdb_staggered"]', '"magic"]', "run.strategies: unknown strategy"),
    ("bad station", 'station = "disk2"', 'station = "disk9"', "disturbance.station: no station"),
    ("bad range", "count = 4}", "count = 0}", "grid.speed_rad_s.count: must be at least 1"),
    ("negative mass", "[18e-3,", "[-18e-3,", "grid.unbalance_mass_kg: masses must be positive"),
    ("no trajectory", "step_s = 4e-5", 'step_s = 4e-5\noptimal_trajectories = ["x.npz"]', "run.optimal_trajectories: no file"),
]


@pytest.mark.parametrize("label,old,new,fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_spec_names_the_key(refused, rig, label, old, new, fragment):
    refused(TINY, old, new, lambda p: load_spec(p, rig), fragment)


def test_cli_refuses_a_bad_spec_with_exit_2(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(TINY.read_text().replace("step_s = 4e-5", "step_s = -1.0"))
    r = relev("sweep", str(p), "--out", str(tmp_path))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "run.step_s" in r.stderr, r.stderr


def test_unreachable_scheduler_is_refused_after_the_connect_timeout(tmp_path):
    t0 = time.perf_counter()
    r = relev("sweep", "tiny", "--out", str(tmp_path), "--scheduler", "tcp://127.0.0.1:9")
    # the refusal comes from the 10 s connect timeout, not from a hang; the
    # wall bound is only there to catch a hang: 10 times the quiet time
    # (about 15 s with Python's start-up and imports), so a loaded machine passes
    assert time.perf_counter() - t0 < 150.0
    assert r.returncode == 2 and "Traceback" not in r.stderr and "no Dask scheduler answered" in r.stderr, r.stderr
    assert "within 10 s" in r.stderr, r.stderr


def test_a_failing_point_is_recorded_not_raised(rig):
    spec = load_spec(TINY, rig)
    rows = evaluate(spec.points[0], spec.run, "/nonexistent/rig.toml")
    assert [r["strategy"] for r in rows] == list(spec.run.strategies)
    assert all(r["outcome"] == "error" and "file not found" in r["message"] for r in rows)


def test_table_round_trip_is_exact(tmp_path):
    rows = [{"point_key": "a", "point_index": 0, "strategy": "none", "x": 0.1 + 0.2, "outcome": "no-rub"}]
    write_table(tmp_path / "t.csv", rows)
    assert read_table(tmp_path / "t.csv") == rows


def _kill_part_way(out: Path, n_points: int) -> int:
    table = out / "tiny.csv"
    p = subprocess.Popen(
        [sys.executable, "-m", "relev.cli", "sweep", "tiny", "--out", str(out), "--workers", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    # waits for the first points, not for a time: the cluster's start-up and
    # the kernel's compilation take 20-30 s on a quiet machine, several times
    # that on a loaded one; 600 s only guards against a hang
    deadline = time.time() + 600
    stored = 0
    while time.time() < deadline and p.poll() is None:
        if table.exists():
            stored = len({r["point_key"] for r in read_table(table)})
            if stored >= 2:
                break
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    return len({r["point_key"] for r in read_table(table)})


def test_killed_sweep_resumes_without_recomputing_and_matches_a_full_run(tmp_path, rig):
    spec = load_spec(TINY, rig)
    n = len(spec.points)
    part = tmp_path / "part"
    stored = _kill_part_way(part, n)
    assert 0 < stored < n, f"the kill landed after {stored} of {n} points"
    before = {r["point_key"] for r in read_table(part / "tiny.csv")}
    r = relev("sweep", "tiny", "--out", str(part), "--workers", "2", "--json")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["stored_before"] == len(before)
    assert not set(s["computed_points"]) & before
    assert len(s["computed_points"]) == len(set(s["computed_points"])) == n - len(before)
    full = tmp_path / "full"
    r = relev("sweep", "tiny", "--out", str(full), "--workers", "1", "--json")
    assert r.returncode == 0, r.stderr
    # same table whatever the interruption and the number of workers
    assert (part / "tiny.csv").read_bytes() == (full / "tiny.csv").read_bytes()
    rows = read_table(full / "tiny.csv")
    assert len(rows) == n * len(spec.run.strategies)
    assert {r["disturbance_outcome"] for r in rows} <= {"rub", "no-rub", "no-free-orbit", "amb-contact"}


def test_a_table_from_another_spec_is_refused(tmp_path):
    r = relev("sweep", "tiny", "--out", str(tmp_path), "--workers", "1")
    assert r.returncode == 0, r.stderr
    other = tmp_path / "other.toml"
    other.write_text(TINY.read_text().replace("strategy_s = 0.15", "strategy_s = 0.1"))
    r = relev("sweep", str(other), "--out", str(tmp_path), "--workers", "1")
    assert r.returncode == 2 and "another SPEC" in r.stderr, r.stderr
    r = relev("atlas", str(tmp_path / "tiny.csv"), "--out", str(tmp_path), "--json")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "tiny.png").exists()
    assert sum(json.loads(r.stdout)["outcome_counts"]["none"].values()) == 16


def test_a_table_from_other_code_is_resumed_only_complete_and_recomputed_by_results(tmp_path, rig):
    from relev.analysis.sweep.table import meta_path
    from relev.sweep_commands import run_sweep

    r = relev("sweep", "tiny", "--out", str(tmp_path), "--workers", "1")
    assert r.returncode == 0, r.stderr
    table = tmp_path / "tiny.csv"
    made = table.read_bytes()
    meta = json.loads(meta_path(table).read_text())
    stale = {**meta, "code_hash": "0123456789abcdef"}
    meta_path(table).write_text(json.dumps(stale))
    # complete: read as it is, nothing computed, the rows keep their code's digest
    r = relev("sweep", "tiny", "--out", str(tmp_path), "--workers", "1", "--json")
    assert r.returncode == 0 and json.loads(r.stdout)["computed_points"] == [], r.stderr
    assert json.loads(meta_path(table).read_text())["code_hash"] == stale["code_hash"]
    # not complete: new points would mix two versions of the code in one table
    rows = read_table(table)
    first = rows[0]["point_key"]
    write_table(table, [row for row in rows if row["point_key"] != first], load_spec(TINY, rig).run.strategies)
    r = relev("sweep", "tiny", "--out", str(tmp_path), "--workers", "1")
    assert r.returncode == 2 and "another version" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert json.loads(meta_path(table).read_text()) == stale
    # relev results computes a table of other code again
    s = run_sweep(None, "tiny", tmp_path, workers=1, recompute_stale=True)
    assert s["stored_before"] == 0 and len(s["computed_points"]) == 16
    assert json.loads(meta_path(table).read_text())["code_hash"] == meta["code_hash"]
    assert table.read_bytes() == made


def test_atlas_refuses_a_missing_table(tmp_path):
    r = relev("atlas", str(tmp_path / "nope.csv"), "--out", str(tmp_path))
    assert r.returncode == 2 and "no such table" in r.stderr
