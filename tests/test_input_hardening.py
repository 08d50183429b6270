"""Bad inputs of every kind are refused the same way: one message on stderr
naming the file (or option) and the key, exit code 2, before any work, and
nothing left behind. One test (or group) per class of failure."""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from relev.cli import main
from relev.model.config import ConfigError
from relev.model.rig import DEFAULT_RIG, load_rig
from relev.model.timeseries import TimeSeries
from relev.model.trajectory import InputTrajectory, TrajectoryError, check_span

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "analysis" / "scenarios"
CASES = ROOT / "ocp" / "cases"
SPECS = ROOT / "analysis" / "sweep_specs"


class Started(Exception):
    """Raised where a command's work would begin: its inputs were accepted."""


def _started(*args, **kwargs):
    raise Started


@pytest.fixture
def no_work(monkeypatch):
    """The heavy entry points of the commands raise :class:`Started`."""
    import relev.ocp_commands as oc
    import relev.sim_commands as sc
    import relev.sweep_commands as wc

    for module, name in (
        (sc, "run_scenario"),
        (sc, "coexistence_map"),
        (oc, "build_rotor"),
        (wc, "open_client"),
    ):
        monkeypatch.setattr(module, name, _started)


def run(capsys, *argv: str) -> tuple[int, str]:
    """``relev ARGV`` in this process: (exit code, stderr); a started command gives -1."""
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = int(exc.code)
    except Started:
        code = -1
    return code, capsys.readouterr().err


def refused_with(capsys, fragments: tuple[str, ...], *argv: str) -> str:
    code, err = run(capsys, *argv)
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for f in fragments:
        assert f in err, err
    return err


def trajectory(tmp_path: Path, rig, name: str = "inputs", **meta) -> Path:
    """A small, valid input trajectory for fig5 (or as ``meta`` makes it)."""
    t = np.linspace(0.0, 0.05, 6)
    tdb = np.zeros((6, 4))
    tdb[:, 1] = 2e-5
    md = {"time_origin_s": 1.7, **meta}
    return InputTrajectory(t, np.zeros((6, 4)), tdb, md).write(tmp_path / name, rig, formats=("npz",))[0]


# --- 1. files that are not text -------------------------------------------------


@pytest.mark.parametrize("content", [b"\xff\xfe\x00\x01binary", "[rig]\nname = 'b\u00e4th'\n".encode("latin-1")])
def test_a_file_that_is_not_utf8_is_a_config_error_naming_it(tmp_path, rig, content):
    from relev.analysis.scenario import load_scenario
    from relev.analysis.sweep.spec import load_spec
    from relev.ocp.case import load_case

    p = tmp_path / "bad.toml"
    p.write_bytes(content)
    for load in (load_rig, load_scenario, load_case, lambda f: load_spec(f, rig)):
        with pytest.raises(ConfigError) as e:
            load(p)
        assert str(e.value).startswith(str(p)) and "UTF-8" in str(e.value)


def test_the_commands_refuse_a_binary_file_with_one_line(tmp_path, capsys, no_work):
    p = tmp_path / "bad.toml"
    p.write_bytes(bytes(range(256)))
    out = tmp_path / "out"
    for argv in (("rig", "--rig", str(p)), ("simulate", str(p)), ("recover", "--case", str(p)), ("sweep", str(p))):
        refused_with(capsys, (str(p), "UTF-8"), *argv, "--out", str(out))
    assert not out.exists()


# --- 2. errors inside worker processes ----------------------------------------


def test_a_config_error_survives_pickling_and_a_worker_process(tmp_path):
    e = ConfigError("rig.toml", "tdb.clearance_m", "must be positive")
    back = pickle.loads(pickle.dumps(e))
    assert (back.path, back.key, back.problem, str(back)) == (e.path, e.key, e.problem, str(e))
    bad = tmp_path / "bad.toml"
    bad.write_text("[rig]\nname = 1\n")
    with ProcessPoolExecutor(1) as ex, pytest.raises(ConfigError) as caught:
        ex.submit(load_rig, str(bad)).result()
    assert str(caught.value).startswith(str(bad)) and "rig.name" in str(caught.value)


def test_map_and_robustness_check_their_inputs_before_any_worker(tmp_path, capsys, no_work, rig):
    bad = tmp_path / "bad.toml"
    bad.write_text(DEFAULT_RIG.read_text().replace("[drive]", "[drive]\nmax_speed_rpm = 1.0", 1))
    out = tmp_path / "out"
    refused_with(capsys, (str(bad), "drive.max_speed_rpm"), "map", "--rig", str(bad), "--out", str(out))
    other = trajectory(tmp_path, rig, rig_hash="0123456789ab", time_origin_s=1.0)
    argv = ("robustness", "--case", "m22g", "--trajectory", str(other), "--out", str(out))
    refused_with(capsys, (str(other), "rig_hash"), *argv)
    assert not out.exists()
    assert run(capsys, *argv, "--allow-other-rig")[0] == -1  # reaches the Dask cluster


def test_a_refused_sweep_leaves_no_file(tmp_path, capsys, no_work, rig):
    # an optimal trajectory without the case its metadata should name: refused
    # after the SPEC is read, where the table's side file used to be written
    traj = trajectory(tmp_path, rig)
    spec = tmp_path / "spec.toml"
    spec.write_text(
        (SPECS / "tiny.toml").read_text().replace("step_s = 4e-5", f'step_s = 4e-5\noptimal_trajectories = ["{traj}"]')
    )
    out = tmp_path / "out"
    refused_with(capsys, (str(traj), "metadata"), "sweep", str(spec), "--out", str(out))
    assert not out.exists()
    # a table of another SPEC in --out: refused, the side file untouched
    out.mkdir()
    (out / "tiny.csv").write_text("point_key,point_index,strategy\n")
    (out / "tiny.csv.meta.json").write_text('{"spec_hash": "other", "rig_hash": "other"}\n')
    refused_with(capsys, ("another SPEC",), "sweep", "tiny", "--out", str(out))
    assert (out / "tiny.csv.meta.json").read_text() == '{"spec_hash": "other", "rig_hash": "other"}\n'


# --- 3. numeric options ----------------------------------------------------------

OPTIONS = [
    (("simulate", "fig5", "--step", "0"), "--step"),
    (("simulate", "fig5", "--step", "nan"), "--step"),
    (("simulate", "fig5", "--step", "-1e-5"), "--step"),
    (("simulate", "fig5", "--ensemble", "0"), "--ensemble"),
    (("map", "--speeds", "900", "1000", "0"), "--speeds"),
    (("map", "--speeds", "-900", "1000", "10"), "--speeds"),
    (("map", "--speeds", "1000", "900", "10"), "--speeds"),
    (("map", "--speeds", "900", "1000", "1e-6"), "--speeds"),
    (("map", "--speeds", "900", "inf", "10"), "--speeds"),
    (("map", "--masses-g", "10", "5"), "--masses-g"),
    (("map", "--masses-g"), "--masses-g"),
    (("map", "--workers", "0"), "--workers"),
    (("map", "--observe", "nan"), "--observe"),
    (("campbell", "--max-speed", "inf"), "--max-speed"),
    (("reduce", "--cutoff", "0"), "--cutoff"),
    (("schedules", "--case", "m22g", "--strokes-mm", "nan"), "--strokes-mm"),
    (("reduction-replay", "--case", "m22g", "--trajectory", "x.npz", "--cutoffs-rad-s", "-1"), "--cutoffs-rad-s"),
    (("robustness", "--case", "m22g", "--samples", "0"), "--samples"),
    (("robustness", "--case", "m22g", "--seed", "-1"), "--seed"),
    (("robustness", "--case", "m22g", "--seed", "7"), "--seed"),  # the design seed
    (("robustness", "--case", "m22g", "--step", "0"), "--step"),
    (("robustness", "--case", "m22g", "--replan-samples", "-1"), "--replan-samples"),
    (("sweep", "tiny", "--workers", "0"), "--workers"),
]


@pytest.mark.parametrize("argv,option", OPTIONS, ids=[" ".join(a) for a, _ in OPTIONS])
def test_a_bad_number_is_refused_naming_the_option(tmp_path, capsys, no_work, argv, option):
    refused_with(capsys, (option,), *argv, "--out", str(tmp_path / "out"))
    assert not (tmp_path / "out").exists()


def test_a_given_step_is_used_as_given():
    from relev.sim_commands import sim_options

    assert sim_options(3e-6, "standard", False, "x").step_s == 3e-6
    assert sim_options(None, "standard", False, "x").step_s == sim_options(None, "paper", False, "y").step_s > 0


# --- 4. --out --------------------------------------------------------------------


def test_an_out_that_cannot_be_a_directory_is_refused(tmp_path, capsys, no_work):
    afile = tmp_path / "afile"
    afile.write_text("x")
    for out in (afile, afile / "below"):
        for argv in (("bode",), ("simulate", "fig5"), ("recover", "--case", "m22g"), ("sweep", "tiny")):
            refused_with(capsys, ("--out", str(out)), *argv, "--out", str(out))
    assert afile.read_text() == "x" and sorted(tmp_path.iterdir()) == [afile]


# --- 5. metadata of input files ------------------------------------------------------


@pytest.mark.parametrize(
    "meta,fragment",
    [
        ({"time_origin_s": float("nan")}, "time_origin_s"),
        ({"time_origin_s": "soon"}, "time_origin_s"),
        ({"format": "relev-inputs/9"}, "format"),
        ({"rig_hash": "0123456789ab"}, "rig_hash"),
    ],
)
def test_bad_trajectory_metadata_is_refused(tmp_path, rig, meta, fragment):
    ts = TimeSeries.read(trajectory(tmp_path, rig))
    ts.metadata.update(meta)
    p = ts.write(tmp_path / "bad", ("npz",))[0]
    with pytest.raises(TrajectoryError) as e:
        InputTrajectory.read(p, rig)
    assert str(e.value).startswith(str(p)) and fragment in str(e.value)


def test_another_rigs_trajectory_needs_the_explicit_override(tmp_path, capsys, no_work, rig):
    p = trajectory(tmp_path, rig, rig_hash="0123456789ab")
    assert InputTrajectory.read(p, rig, allow_other_rig=True).metadata["rig_hash"] == "0123456789ab"
    out = str(tmp_path / "out")
    refused_with(capsys, (str(p), "rig_hash", "--allow-other-rig"), "simulate", "fig5", "--inputs", str(p), "--out", out)
    assert run(capsys, "simulate", "fig5", "--inputs", str(p), "--allow-other-rig", "--out", out)[0] == -1
    for argv in (("recover", "--case", "m22g", "--guess"), ("reduction-replay", "--case", "m22g", "--trajectory")):
        refused_with(capsys, (str(p), "rig_hash"), *argv, str(p), "--out", out)


def test_inputs_outside_the_run_are_refused(tmp_path, capsys, no_work, rig):
    before = trajectory(tmp_path, rig, "before", time_origin_s=-1.0)
    after = trajectory(tmp_path, rig, "after", time_origin_s=3.0)  # fig5 runs 3 s
    for p, word in ((before, "before the run starts"), (after, "after the run ends")):
        with pytest.raises(TrajectoryError, match=word):
            check_span(InputTrajectory.read(p, rig), 0.0, 3.0)
        refused_with(capsys, (str(p), "time_origin_s", word), "simulate", "fig5", "--inputs", str(p), "--out", str(tmp_path))


# --- 6. tables given to relev atlas ----------------------------------------------------


def _table(tmp_path: Path, rig) -> Path:
    from relev.analysis.sweep.spec import load_spec
    from relev.analysis.sweep.table import write_table

    rows = [
        {**pt.columns(), "strategy": s, "outcome": "recovered", "peak_contact_force_N": 120.5, "message": ""}
        for pt in load_spec("tiny", rig).points[:3]
        for s in ("none", "tdb_together")
    ]
    return write_table(tmp_path / "table.csv", rows)


def test_atlas_refuses_a_table_it_cannot_draw_with_one_line(tmp_path, capsys, rig, monkeypatch):
    from relev.analysis.sweep.atlas import Atlas

    monkeypatch.setattr(Atlas, "plot", _started)
    good = _table(tmp_path, rig)
    assert run(capsys, "atlas", str(good), "--out", str(tmp_path / "drawn"))[0] == -1
    lines = good.read_text().splitlines()
    header = lines[0].split(",")
    drop, speed = header.index("mass_kg"), header.index("speed_rad_s")
    slow = lines[1].split(",")
    slow[speed] = "fast"
    cases = {
        "missing column": "\n".join(",".join(c for k, c in enumerate(x.split(",")) if k != drop) for x in lines),
        "row cut short": "\n".join([*lines[:-1], lines[-1][: len(lines[-1]) // 2]]),
        "not a number": "\n".join([lines[0], ",".join(slow), *lines[2:]]),
    }
    for name, text in cases.items():
        p = tmp_path / f"{name.replace(' ', '_')}.csv"
        p.write_text(text + "\n")
        refused_with(capsys, (str(p),), "atlas", str(p), "--out", str(tmp_path / "o"))
    refused_with(capsys, (str(tmp_path), "directory"), "atlas", str(tmp_path), "--out", str(tmp_path / "o"))
    refused_with(capsys, ("no such table",), "atlas", str(tmp_path / "none.csv"), "--out", str(tmp_path / "o"))
    assert not (tmp_path / "o").exists()


# --- 7. schedules and windows of scenario files --------------------------------------

SCHEDULES = [
    ("follow stops before it starts", 'tdb = "A"\nstart_s = 1.7', 'tdb = "A"\nstart_s = 1.7\nstop_s = 1.5', "strategy[0].stop_s"),
    ("disturbance after the run", "start_s = 1.2", "start_s = 3.5", "disturbance[0].start_s"),
    ("strategy after the run", "start_s = 2.0", "start_s = 4.0", "strategy[1].start_s"),
    ("window after the run", "after_strategy = [2.6, 3.0]", "after_strategy = [2.6, 3.2]", "windows.after_strategy"),
    (
        "window before the run",
        "before_disturbance = [1.0, 1.2]",
        "before_disturbance = [-1.0, 1.2]",
        "windows.before_disturbance",
    ),
]


@pytest.mark.parametrize("label,old,new,key", SCHEDULES, ids=[s[0] for s in SCHEDULES])
def test_schedules_and_windows_outside_the_run_are_refused(refused, label, old, new, key):
    from relev.analysis.scenario import load_scenario

    refused(SCENARIOS / "fig5.toml", old, new, load_scenario, key)


# --- 8. rig consistency --------------------------------------------------------------


def test_rig_consistency_names_the_key_the_file_gives(refused):
    text = DEFAULT_RIG.read_text()
    refused(DEFAULT_RIG, 'name = "disk2"', 'name = "disk1"', load_rig, "disk[1].name: 'disk1' already names disk[0]")
    first_mass = text[text.index("[[disk]]") :].split("mass_kg = ", 1)[1].split("\n", 1)[0]
    refused(DEFAULT_RIG, f"mass_kg = {first_mass}", "mass_kg = 1e30", load_rig, "disk[0].mass_kg")
    refused(DEFAULT_RIG, "\nclearance_m", "\nclearance_mm", load_rig, "unknown key; did you mean clearance_m?")


def test_duplicate_bearing_stations_are_refused(tmp_path):
    text = DEFAULT_RIG.read_text()
    for table in ("amb", "tdb"):
        at = text.index(f"[[{table}.station]]")
        first = text[at:].split('name = "', 1)[1].split('"', 1)[0]
        second_at = text.index(f"[[{table}.station]]", at + 1)
        second = text[second_at:].split('name = "', 1)[1].split('"', 1)[0]
        p = tmp_path / f"{table}.toml"
        p.write_text(text[:second_at] + text[second_at:].replace(f'name = "{second}"', f'name = "{first}"', 1))
        with pytest.raises(ConfigError, match=rf"{table}\.station\[1\]\.name: '{first}' already names {table}\.station\[0\]"):
            load_rig(p)


def test_a_misspelt_optional_key_gets_a_suggestion(refused):
    from relev.ocp.case import load_case

    refused(CASES / "m22g.toml", "[ocp]", "[ocp]\nsigma_factr = 0.1", load_case, "ocp.sigma_factr: unknown key; did you mean")


# --- 9. interrupts ----------------------------------------------------------------------


def test_a_guard_turns_ctrl_c_into_keyboard_interrupt():
    from relev.ocp.interrupts import check, interrupt_guard

    before = signal.getsignal(signal.SIGINT)  # ignored when the suite runs in the background
    threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT)).start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt), interrupt_guard():
        while time.perf_counter() - t0 < 10.0:
            time.sleep(0.01)
    assert time.perf_counter() - t0 < 5.0
    check()  # outside a guard: nothing pending
    assert signal.getsignal(signal.SIGINT) is before


def _ctrl_c_acts() -> None:
    """In a child before it starts: Ctrl-C acts as on a terminal, even when the
    suite runs in the background (where a shell starts it with SIGINT ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _ctrl_c_at_iteration(n_x: int, at: int = 3):
    """An IPOPT iteration callback that has Ctrl-C sent once the solve is under way."""
    import casadi as ca

    class CtrlC(ca.Callback):
        def __init__(self) -> None:
            ca.Callback.__init__(self)
            self.iteration = 0
            self.construct("ctrl_c", {})

        def get_n_in(self) -> int:
            return ca.nlpsol_n_out()

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return ca.nlpsol_out(i)

        def get_sparsity_in(self, i: int):
            name = ca.nlpsol_out(i)
            if name == "f":
                return ca.Sparsity.dense(1)
            if name in ("x", "lam_x"):
                return ca.Sparsity.dense(n_x)
            return ca.Sparsity(0, 0)

        def eval(self, args):
            self.iteration += 1
            if self.iteration == at:
                # sent from another thread, as a terminal's Ctrl-C is: it reaches
                # the solver between two iterations, not inside this callback
                threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
            return [0]

    return CtrlC()


def test_an_ipopt_solve_stopped_by_ctrl_c_raises_instead_of_returning():
    import casadi as ca

    from relev.ocp.interrupts import check, interrupt_guard

    n = 3000
    x, u = ca.SX.sym("x", n), ca.SX.sym("u", n - 1)
    nlp = {"x": ca.vertcat(x, u), "f": ca.sumsqr(u) + (x[-1] - 1) ** 4, "g": x[1:] - x[:-1] - ca.sin(u)}
    ctrl_c = _ctrl_c_at_iteration(2 * n - 1)
    opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-300, "ipopt.max_iter": 100000}
    opts.update({"ipopt.acceptable_iter": 0, "iteration_callback": ctrl_c})
    solver = ca.nlpsol("s", "ipopt", nlp, opts)
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt), interrupt_guard():
        solver(x0=0.0, lbg=0.0, ubg=0.0)
        # CasADi caught the interrupt and returned, as from a failure
        assert solver.stats()["return_status"] in ("NonIpopt_Exception_Thrown", "User_Requested_Stop")
        check()
    assert time.perf_counter() - t0 < 5.0 and ctrl_c.iteration >= 3


WATCHDOG = """
import signal, threading, time
from relev.ocp.interrupts import interrupt_guard
with interrupt_guard():
    # the main thread stuck where no signal reaches it, as in a compiled solver;
    # "ready" comes from another thread once the main thread is inside the
    # sleep: a signal arriving while it still runs bytecode would run the
    # handler there, as it does between a real solver's iterations
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    threading.Timer(0.5, lambda: print("ready", flush=True)).start()
    time.sleep(60)
"""


def test_ctrl_c_ends_the_process_when_a_compiled_call_does_not_return():
    p = subprocess.Popen(
        [sys.executable, "-c", WATCHDOG], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_ctrl_c_acts
    )
    assert p.stdout.readline().strip() == "ready"
    t0 = time.perf_counter()
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=20)
    assert p.returncode == 130 and err == "relev: interrupted\n"
    assert time.perf_counter() - t0 < 10.0


@pytest.mark.slow  # brings the 22 g case into rub and starts building its OCP
def test_ctrl_c_during_the_ocp_stops_recover_with_exit_130(tmp_path):
    """``relev recover`` interrupted once its OCP phase is under way (the
    solver's construction, then the solve): exit 130 within 10 s, one line,
    no trajectory."""
    cmd = [sys.executable, "-m", "relev.cli", "recover", "--case", "m22g", "--out", str(tmp_path)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_ctrl_c_acts)
    lines = []
    try:
        for line in p.stderr:
            lines.append(line)
            if line.startswith("ocp:"):
                break
        assert lines and lines[-1].startswith("ocp:"), "".join(lines)
        t0 = time.perf_counter()
        p.send_signal(signal.SIGINT)
        _, rest = p.communicate(timeout=30)
        elapsed = time.perf_counter() - t0
    finally:
        p.kill()
    assert p.returncode == 130 and elapsed < 10.0, (elapsed, rest)
    assert "Traceback" not in rest and rest.strip().splitlines()[-1] == "relev: interrupted", rest
    assert not list(tmp_path.rglob("optimal_inputs.*"))


def test_an_unconverged_run_removes_an_earlier_trajectory(tmp_path, monkeypatch, rig):
    import relev.ocp.recover as rc
    from relev.ocp.case import load_case

    case = load_case("m22g", rig)
    old = tmp_path / case.name
    old.mkdir()
    for ext in ("csv", "mat", "npz"):
        (old / f"optimal_inputs.{ext}").write_text("an earlier run")
    rec = SimpleNamespace(
        solution=SimpleNamespace(success=False, status="Maximum_Iterations_Exceeded"),
        files=[],
        strategies={},
        plot=lambda stem, pdf: [],
        summary=lambda: {"case": case.name},
    )
    monkeypatch.setattr(rc, "solve_case", lambda *a, **k: rec)
    monkeypatch.setattr(rc, "paper_strategies", lambda *a, **k: {})
    rc.recover(case, rig, None, None, tmp_path, progress=False)
    assert not list(old.glob("optimal_inputs.*")) and (old / "summary.json").exists()
