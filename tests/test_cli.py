"""The relev command: JSON on stdout only, errors with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys


def relev(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "relev.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_help_lists_the_subcommands():
    r = relev("--help")
    assert r.returncode == 0
    for cmd in ("rig", "amb", "campbell", "bode", "reduce", "simulate", "map", "recover", "schedules", "results"):
        assert cmd in r.stdout


def test_bode_json_reports_peaks_and_bands(tmp_path):
    r = relev("bode", "--json", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    case = d["cases"]["disk1-3"]["tdb_A"]
    assert case["bands_above_clearance_rad_s"] and case["peak_amplitude_m"] > 4e-4
    assert (tmp_path / "figure2_equivalent.png").exists()


def test_missing_inputs_file_is_a_clear_error(tmp_path):
    r = relev("simulate", "fig5", "--inputs", str(tmp_path / "none.csv"), "--out", str(tmp_path))
    assert r.returncode == 2
    assert "none.csv" in r.stderr and "Traceback" not in r.stderr


def test_bad_command_arguments_exit_2_with_one_message(tmp_path):
    cases = [
        (("results", "--only", "campbel", "--out", str(tmp_path)), "campbel"),
        (("robustness", "--case", "m22g", "--samples", "0", "--out", str(tmp_path)), "--samples"),
        (("schedules", "--case", "m22g", "--strokes-mm", "0.5", "--out", str(tmp_path)), "--strokes-mm"),
        (
            ("reduction-replay", "--case", "m22g", "--trajectory", "x.npz", "--cutoffs-rad-s", "0", "--out", str(tmp_path)),
            "--cutoffs-rad-s",
        ),
    ]
    for args, fragment in cases:
        r = relev(*args)
        assert r.returncode == 2, r.stderr
        assert fragment in r.stderr and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_guess_for_another_start_is_refused(tmp_path):
    """``recover --guess`` and ``reduction-replay --trajectory`` with a
    trajectory whose time origin is not the case's OCP start: exit 2, one
    message naming the file and the key, before any simulation, and nothing
    written."""
    import numpy as np

    from relev.model.rig import load_rig
    from relev.model.trajectory import InputTrajectory

    rig = load_rig()
    t = np.linspace(0.0, 0.01, 5)
    path = InputTrajectory(t, np.zeros((5, 4)), np.zeros((5, 4)), {"time_origin_s": 0.5}).write(
        tmp_path / "early", rig, formats=("npz",)
    )[0]
    out = tmp_path / "out"
    for args in (("recover", "--case", "m22g", "--guess"), ("reduction-replay", "--case", "m22g", "--trajectory")):
        r = relev(*args, str(path), "--out", str(out))
        assert r.returncode == 2, r.stderr
        assert "early.npz" in r.stderr and "time_origin_s" in r.stderr and "Traceback" not in r.stderr
        assert not out.exists() or list(out.iterdir()) == []
