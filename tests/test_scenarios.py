"""Scenario files: the paper's five load; bad files are refused with one clear message."""

from __future__ import annotations

import subprocess
import sys

import pytest

from relev.analysis.scenario import SCENARIO_DIR, load_scenario

NAMES = ["fig3", "fig4", "fig5", "fig6", "fig7"]


@pytest.mark.parametrize("name", NAMES)
def test_paper_scenarios_load_and_match_the_rig(rig, name):
    sc = load_scenario(name, rig)
    assert sc.name == name
    assert sc.duration_s > 0


def test_scenarios_encode_the_paper_timeline(rig):
    f5, f7 = load_scenario("fig5", rig), load_scenario("fig7", rig)
    assert [(f.tdb, f.start_s) for f in f5.follow] == [("A", 1.7), ("B", 2.0)]
    d = f5.disturbances[0]
    assert (d.station, d.force_n, d.start_s, d.duration_s) == ("disk2", 600.0, 1.2, 0.1)
    s = f7.synchronous[0]
    assert (s.disks, s.start_s, s.stop_s) == (("disk2", "disk3"), 1.8, 2.2)


BAD = [
    ("unknown key", "duration_s = 3.0", "duration_s = 3.0\ndurration_s = 2.0", "scenario.durration_s: unknown key"),
    ("negative force", "force_n = 600.0", "force_n = -600.0", "disturbance[0].force_n: must be positive"),
    ("unknown strategy", 'kind = "tdb_follow"', 'kind = "tdb_push"', "strategy[0].kind: must be one of"),
    ("bad station", 'station = "disk2"', 'station = "disk9"', "disturbance[0].station: no station 'disk9'"),
    ("bad tdb", 'tdb = "A"', 'tdb = "C"', "strategy[0].tdb: no TDB 'C'"),
    ("missing speed", "[speed]\nconstant_rad_s = 1170.0", "[speed]", "speed.times_s: missing key"),
    (
        "bad outcome",
        'paper_outcome = "contact-free"',
        'paper_outcome = "fine"',
        "scenario.paper_outcome: must be one of",
    ),
]


@pytest.mark.parametrize("label,old,new,fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_scenario_is_refused(refused, rig, label, old, new, fragment):
    refused(SCENARIO_DIR / "fig5.toml", old, new, lambda p: load_scenario(p, rig), fragment)


def test_cli_refuses_a_bad_scenario_with_exit_2(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text((SCENARIO_DIR / "fig5.toml").read_text().replace("start_s = 1.7", "start_s = -1.7", 1))
    r = subprocess.run(
        [sys.executable, "-m", "relev.cli", "simulate", str(p), "--out", str(tmp_path)], capture_output=True, text=True
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "strategy[0].start_s" in r.stderr
