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


def test_every_subcommand_has_a_description_and_every_option_help_and_its_default():
    import argparse

    from relev.cli import SUBCOMMANDS, build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(sub.choices) == {c.name for c in SUBCOMMANDS}
    for name, p in sub.choices.items():
        assert p.description and "\n" not in p.description, name
        text = p.format_help()
        for a in p._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            assert a.help, (name, a.dest)
            if a.option_strings and not a.required:
                shown = p._get_formatter()._get_help_string(a)
                assert "(default" in shown, (name, a.option_strings, shown)
        assert "(default: off)" in text  # --json, a flag


def test_help_lists_the_shipped_scenarios_cases_and_specs():
    from relev.analysis.scenario import SCENARIO_DIR
    from relev.analysis.sweep.spec import SWEEP_DIR
    from relev.ocp.case import available_cases

    helps = {c: relev(c, "--help") for c in ("simulate", "recover", "schedules", "reduction-replay", "robustness", "sweep")}
    assert all(r.returncode == 0 for r in helps.values())
    flat = {c: " ".join(r.stdout.split()) for c, r in helps.items()}
    assert all(p.stem in flat["simulate"] for p in SCENARIO_DIR.glob("*.toml"))
    assert all(p.stem in flat["sweep"] for p in SWEEP_DIR.glob("*.toml"))
    for c in ("recover", "schedules", "reduction-replay", "robustness"):
        assert ", ".join(available_cases()) in flat[c], c


def test_a_missing_scenario_case_or_spec_name_lists_those_that_exist(tmp_path):
    from relev.analysis.scenario import SCENARIO_DIR
    from relev.ocp.case import CASE_DIR, available_cases

    cases = [
        (("simulate", "fig9"), "fig3, fig4"),
        (("recover", "--case", "m99g"), ", ".join(available_cases())),
        (("robustness", "--case", "m99g"), ", ".join(available_cases())),
        (("schedules", "--case", "m99g"), ", ".join(available_cases())),
        (("sweep", "nosuch"), "tiny"),
    ]
    for args, listed in cases:
        r = relev(*args, "--out", str(tmp_path))
        assert r.returncode == 2, r.stderr
        assert r.stderr.count("\n") == 1 and listed in r.stderr and args[-1] in r.stderr, r.stderr
        assert "Traceback" not in r.stderr and "site-packages" not in r.stderr
        assert str(SCENARIO_DIR.parent) not in r.stderr and str(CASE_DIR) not in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_results_index_alone_prints_json_only(tmp_path):
    r = relev("results", "--only", "index", "--json", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == {"written": []}
    assert (tmp_path / "README.md").exists()


def test_results_runs_each_part_with_its_options_into_its_folder(tmp_path, monkeypatch):
    """The pipeline's wiring, with every part's function replaced by a recorder."""
    from relev import linear_commands as lc
    from relev import ocp_commands as oc
    from relev import orbit_commands as rc
    from relev import results
    from relev import sim_commands as sc
    from relev import sweep_commands as wc

    calls = []

    def recorder(name):
        def run(*args, **kw):
            calls.append((name, args, kw))
            return {"fake": name}

        return run

    for mod, names in (
        (lc, ("run_amb", "run_campbell", "run_bode", "run_reduce")),
        (sc, ("run_map",)),
        (oc, ("run_schedules", "run_reduction_replay")),
        (rc, ("run_orbits", "run_sensitivity")),
        (wc, ("run_sweep", "run_robustness")),
    ):
        for n in names:
            monkeypatch.setattr(mod, n, recorder(n))
    monkeypatch.setattr(results, "_scenarios", lambda rig, root, pdf: {n: {} for n in results.RESULT_SCENARIOS})
    monkeypatch.setattr(results, "_recover", lambda rig, root, pdf, cases=None: {"m22g": {}})
    monkeypatch.setattr(results, "write_index", lambda root: root / "README.md")
    traj = tmp_path / "recovery" / "m22g" / "optimal_inputs.npz"
    traj.parent.mkdir(parents=True)
    traj.write_bytes(b"")
    (traj.parent / "summary.json").write_text(json.dumps({"case": "m22g"}))

    done = results.run_results(None, tmp_path, pdf=True, echo=False)
    linear = ["amb", "campbell", "bode", "bode_controller", "reduce"]
    rest = ["map", "orbits", "sensitivity", "schedules_m22g_tdb", "schedules_m24g_tdb", "recover"]
    rest += ["reduction_replay_m22g", "atlas", "robustness_m22g", "robustness_m24g"]
    rest += [f"robustness_m24g_{k}" for k in results.ROBUSTNESS_KINDS]
    assert sorted(done) == sorted([*linear, *results.RESULT_SCENARIOS, *rest])
    by = {}
    for name, args, kw in calls:
        by.setdefault(name, []).append((args, kw))
        assert args[0] is None, name  # the default rig
        assert kw.get("pdf", True) is True, name  # every part that draws gets pdf
    assert by["run_amb"] == [((None, tmp_path / "amb"), {"pdf": True})]
    assert [kw["bearing"] for _, kw in by["run_bode"]] == ["equivalent", "controller"]
    assert {a[1] for a, _ in by["run_bode"]} == {tmp_path / "figure2"}
    assert by["run_reduce"] == [((None, tmp_path / "reduction"), {"cutoff": 6000.0})]
    assert by["run_campbell"][0][1]["max_speed"] == 3000.0
    assert by["run_map"][0][0][1] == tmp_path / "coexistence" and by["run_map"][0][1]["speeds"] == (850.0, 1300.0, 25.0)
    assert [a[1] for a, _ in by["run_schedules"]] == ["m22g_tdb", "m24g_tdb"]
    assert by["run_reduction_replay"][0][0] == (None, "m22g", str(traj), tmp_path / "reduction_replay")
    assert by["run_sweep"][0][0] == (None, "atlas", tmp_path / "atlas")
    (args, kw) = by["run_robustness"][0]
    assert args == (None, "m22g", tmp_path / "robustness")
    assert kw["recovery_dir"] == str(tmp_path / "recovery") and kw["samples"] == 200
    assert kw["replan_samples"] == results.ROBUSTNESS_CASES["m22g"] and not kw["without_plan"]
    (args, kw) = by["run_robustness"][1]
    assert args == (None, "m24g", tmp_path / "robustness") and kw["without_plan"]  # no committed optimum for it
    alone = by["run_robustness"][2:]
    assert [kw["perturb"] for _, kw in alone] == [(k,) for k in results.ROBUSTNESS_KINDS]
    assert all(kw["samples"] == 40 and kw["without_plan"] for _, kw in alone)


def test_convert_writes_the_other_containers_with_units_and_metadata(tmp_path):
    from pathlib import Path

    import numpy as np

    from relev.model.timeseries import TimeSeries

    t = np.linspace(0.0, 0.01, 11)
    src = TimeSeries({"time_s": t, "amb_A+45_current_A": np.sin(t)}, {"time_s": "s", "amb_A+45_current_A": "A"}, {"case": "x"})
    npz = src.write(tmp_path / "traj", ("npz",))[0]
    r = relev("convert", str(npz), "--out", str(tmp_path / "conv"), "--to", "csv", "mat", "--json")
    assert r.returncode == 0, r.stderr
    written = json.loads(r.stdout)["written"]
    assert sorted(Path(p).suffix for p in written) == [".csv", ".mat"]
    for p in written:
        back = TimeSeries.read(p)
        assert back.units == src.units and back.metadata["case"] == "x"
        assert np.allclose(back.channels["amb_A+45_current_A"], src.channels["amb_A+45_current_A"], rtol=1e-12)


def test_the_robustness_perturbations_the_cli_offers_are_the_studys():
    from relev.defaults import ROBUSTNESS_KINDS
    from relev.ocp.robustness import PERTURBATIONS

    assert ROBUSTNESS_KINDS == PERTURBATIONS
