"""Case files: every shipped one loads, bad ones are refused with the file and key; the robustness checkpoint."""

from __future__ import annotations

import subprocess
import sys

import pytest

from relev.ocp.case import CASE_DIR, available_cases, load_case

BAD = [
    ("unknown key", 'inputs = "both"', 'inputs = "both"\nintputs = 3', "ocp.intputs: unknown key"),
    ("bad input set", 'inputs = "both"', 'inputs = "all"', "ocp.inputs: must be one of"),
    ("current above bias", "max_current_a = 2.0", "max_current_a = 9.0", "ocp.max_current_a: exceeds the bias current"),
    (
        "bad disk",
        'disks = ["disk1", "disk2", "disk3"]',
        'disks = ["disk7", "disk2", "disk3"]',
        "unbalance.disks: no disk 'disk7'",
    ),
    ("negative mass", "mass_kg = 22.0e-3", "mass_kg = -22.0e-3", "unbalance.mass_kg: must be positive"),
    ("phases short", "phases_deg = [10.0, 0.0, -10.0]", "phases_deg = [10.0, 0.0]", "unbalance.phases_deg: expected 3 numbers"),
    ("window too long", "contact_revolutions = 1", "contact_revolutions = 6", "ocp.contact_revolutions: must leave the final"),
    (
        "orbit hold into the window",
        "contact_revolutions = 1",
        "contact_revolutions = 1\norbit_hold_revolutions = 6",
        "ocp.orbit_hold_revolutions: must leave",
    ),
    ("disturbance at no station", 'station = "disk2"', 'station = "disk9"', "disturbance.station: no station 'disk9'"),
    ("an old-style key", "settle_s = 0.7", "settle_s = 0.7\nhandover_follow_s = 0.3", "rub.handover_follow_s: unknown key"),
    (
        "integral tolerance not positive",
        "contact_revolutions = 1",
        "contact_revolutions = 1\nterminal_integral_current_tolerance_a = 0.0",
        "ocp.terminal_integral_current_tolerance_a: must be positive",
    ),
    (
        "splice flag not a boolean",
        "contact_revolutions = 1",
        "contact_revolutions = 1\nguess_orbit_after_window = 1",
        "ocp.guess_orbit_after_window",
    ),
]


@pytest.mark.parametrize("label,old,new,fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_case_file_is_refused(refused, rig, label, old, new, fragment):
    refused(CASE_DIR / "m22g.toml", old, new, lambda p: load_case(p, rig), fragment)


def test_every_shipped_case_loads_and_the_results_run_names_them(rig):
    """Each case file under ``ocp/cases`` passes the loader's checks under its
    own name, and ``relev results`` asks only for cases that exist (each run
    with the inputs its file gives)."""
    from relev.defaults import RESULT_CASES, RESULT_GUESSED_CASES, SCHEDULE_CASES

    cases = {name: load_case(name, rig) for name in available_cases()}
    assert all(c.name == name for name, c in cases.items())
    assert set(RESULT_CASES) | set(RESULT_GUESSED_CASES) | set(SCHEDULE_CASES) <= set(cases)
    # each guess is written by the schedules part, which runs first
    assert all(rel.split("/")[:2] in (["schedules", n] for n in SCHEDULE_CASES) for rel in RESULT_GUESSED_CASES.values())
    assert [cases[n].inputs for n in RESULT_CASES] == ["both", "both", "tdb", "tdb", "both"]
    assert cases["m24g_tdb"].inputs == "tdb"


def test_the_orbit_is_spliced_into_the_cold_guess_after_the_window_unless_the_case_says_not(rig):
    from relev.ocp.start import spliced_nodes

    case = load_case("m22g", rig)
    assert case.guess_orbit_after_window
    spliced = spliced_nodes(case, warm=False)
    assert spliced[0] == case.fine_intervals + 1 and spliced[-1] == case.n_intervals
    assert spliced_nodes(case, warm=True).size == 0
    assert spliced_nodes(load_case("m22g_tdb", rig), warm=False).size == 0


def test_cli_refuses_a_bad_case_with_exit_2(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text((CASE_DIR / "m22g.toml").read_text().replace("horizon_revolutions = 6", "horizon_revolutions = 1"))
    r = subprocess.run(
        [sys.executable, "-m", "relev.cli", "recover", "--case", str(p), "--out", str(tmp_path)], capture_output=True, text=True
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "ocp.horizon_revolutions" in r.stderr


def test_robustness_resumes_from_its_checkpoint_without_recomputing(tmp_path):
    """The mapper stands in for the simulations: this checks the bookkeeping."""
    import dataclasses
    import json

    from relev.ocp.robustness import Job, robustness

    traj = tmp_path / "inputs.npz"
    traj.write_bytes(b"first")
    job = Job(str(CASE_DIR / "m22g.toml"), None, str(traj), 1e-5)
    seen: list[int] = []

    def mapper(fn, items, job_, stop=None):
        for k, p in enumerate(items):
            if len(seen) == stop:
                raise KeyboardInterrupt
            seen.append(p.index)
            row = {**dataclasses.asdict(p), "rub": True, "message": "", "optimal_success": False}
            if p.index < job_.replan_samples:
                row["replan_converged"] = False
            yield k, row

    ck = tmp_path / "ck.json"
    with pytest.raises(KeyboardInterrupt):
        robustness(job, 6, 0, lambda fn, items, j: mapper(fn, items, j, stop=4), progress=False, checkpoint=ck)
    resumed = robustness(job, 6, 0, mapper, progress=False, checkpoint=ck)
    assert seen == [0, 1, 2, 3, 4, 5]
    whole = robustness(job, 6, 0, mapper, progress=False)
    assert json.loads(json.dumps(resumed.rows)) == json.loads(json.dumps(whole.rows))
    seen.clear()
    robustness(job, 6, 1, mapper, progress=False, checkpoint=ck)  # another seed: nothing reused
    assert seen == list(range(6))
    # more re-planned samples: only those that lack the arm are run again; fewer: none
    seen.clear()
    more = robustness(dataclasses.replace(job, replan_samples=2), 6, 1, mapper, progress=False, checkpoint=ck)
    assert seen == [0, 1] and sum("replan_converged" in r for r in more.rows) == 2
    seen.clear()
    fewer = robustness(dataclasses.replace(job, replan_samples=1), 6, 1, mapper, progress=False, checkpoint=ck)
    assert seen == [] and [r["index"] for r in fewer.rows if "replan_converged" in r] == [0]
    traj.write_bytes(b"solved again")  # same file name, other trajectory: nothing reused
    robustness(job, 6, 1, mapper, progress=False, checkpoint=ck)
    assert seen == list(range(6))
