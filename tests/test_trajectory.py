"""The input-trajectory format: round trips, refusals, and replay in the simulator."""

from __future__ import annotations

import numpy as np
import pytest

from relev.model.simulation.inputs import SimSetup, SpeedProfile
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.timeseries import TimeSeries
from relev.model.trajectory import InputTrajectory, TrajectoryError, amb_axes
from relev.model.unbalance import Unbalance


def sample(rig, n=201, t1=0.2):
    t = np.linspace(0.0, t1, n)
    amb = np.column_stack([0.5 * np.sin(2 * np.pi * 40 * t + k) for k in range(4)])
    tdb = np.column_stack([4e-5 * np.sin(2 * np.pi * 30 * t + k) for k in range(4)])
    return InputTrajectory(t, amb, tdb, {"case": "test", "solver_status": "n/a", "note": ""})


@pytest.mark.parametrize("fmt", ["csv", "mat", "npz"])
def test_round_trip(tmp_path, rig, fmt):
    tr = sample(rig)
    tr.write(tmp_path / "tr", rig, (fmt,))
    back = InputTrajectory.read(tmp_path / f"tr.{fmt}", rig)
    assert np.allclose(back.times_s, tr.times_s)
    assert np.allclose(back.amb_current_a, tr.amb_current_a, rtol=1e-9)
    assert np.allclose(back.tdb_demand_m, tr.tdb_demand_m, rtol=1e-9)
    assert back.metadata["case"] == "test" and back.metadata["rig_hash"] == rig.hash
    assert back.metadata["note"] == ""  # MAT keeps an empty string as an empty char array


def write_raw(tmp_path, rig, mutate):
    tr = sample(rig)
    ts = tr.timeseries(rig)
    mutate(ts)
    ts.write(tmp_path / "raw", ("csv",))
    return tmp_path / "raw.csv"


def drop(name):
    return lambda ts: (ts.channels.pop(name), ts.units.pop(name))


def unit(name, u):
    return lambda ts: ts.units.__setitem__(name, u)


def setval(name, k, v):
    def f(ts):
        ts.channels[name] = ts.channels[name].copy()
        ts.channels[name][k] = v

    return f


@pytest.mark.parametrize(
    "mutate,fragment",
    [
        (drop("amb_A+45_current_A"), "missing channel 'amb_A+45_current_A'"),
        (drop("tdb_B-45_demand_m"), "missing channel 'tdb_B-45_demand_m'"),
        (unit("tdb_A+45_demand_m", "mm"), "has unit 'mm', expected 'm'"),
        (unit("amb_B+45_current_A", "mA"), "has unit 'mA', expected 'A'"),
        (setval("time_s", 5, 0.0), "not strictly increasing"),
        (setval("amb_A-45_current_A", 3, 9.0), "beyond the bias current"),
        (setval("tdb_A+45_demand_m", 3, 3e-4), "beyond the 0.1 mm stroke"),
    ],
    ids=["missing amb", "missing tdb", "tdb unit", "amb unit", "time base", "current limit", "stroke"],
)
def test_bad_trajectory_is_refused(tmp_path, rig, mutate, fragment):
    p = write_raw(tmp_path, rig, mutate)
    with pytest.raises(TrajectoryError) as e:
        InputTrajectory.read(p, rig)
    assert str(p) in str(e.value) and fragment in str(e.value), str(e.value)


def test_force_channels_are_accepted_and_converted(tmp_path, rig):
    from relev.model.amb import linearisation

    ki, _ = linearisation(rig.amb)

    def to_force(ts):
        for a in amb_axes(rig):
            ts.channels[f"amb_{a}_force_N"] = ts.channels.pop(f"amb_{a}_current_A") * ki
            ts.units[f"amb_{a}_force_N"] = "N"
            ts.units.pop(f"amb_{a}_current_A")

    back = InputTrajectory.read(write_raw(tmp_path, rig, to_force), rig)
    assert np.allclose(back.amb_current_a, sample(rig).amb_current_a)


def test_replay_reproduces_the_file_inputs(tmp_path, rig, sim_model):
    tr = sample(rig)
    tr.metadata["time_origin_s"] = 0.05
    tr.write(tmp_path / "tr", rig, ("npz",))
    back = InputTrajectory.read(tmp_path / "tr.npz", rig)
    setup = SimSetup(0.3, SpeedProfile.constant(0.0), Unbalance.on_disks(rig, {"disk2": 0.0}), True, inputs=[back.to_table()])
    res = simulate(sim_model, setup, SimOptions(progress=False, record_every=1))
    t = res.time_s
    ch = res.channels
    inside = (t > 0.06) & (t < 0.24)
    for k, a in enumerate(amb_axes(rig)):
        expected = np.interp(t[inside] - 0.05, tr.times_s, tr.amb_current_a[:, k])
        assert np.allclose(ch[f"amb_{a}_input_A"][inside], expected, atol=1e-12)
    for j, name in enumerate(rig.tdb.stations):
        e = sim_model.axis_tdb
        for d, c in enumerate("xy"):
            expected = sum(np.interp(t[inside] - 0.05, tr.times_s, tr.tdb_demand_m[:, 2 * j + k]) * e[k, d] for k in range(2))
            assert np.allclose(ch[f"tdb_{name.name}_piston_demand_{c}_m"][inside], expected, atol=1e-12)
    # outside the file's time base the inputs are zero
    assert np.all(ch["tdb_A_piston_demand_x_m"][t < 0.05] == 0.0)


def test_timeseries_carries_units_and_metadata(tmp_path):
    ts = TimeSeries({"time_s": np.arange(3.0), "f_N": np.ones(3)}, {"time_s": "s", "f_N": "N"}, {"rig_hash": "abc"})
    for p in ts.write(tmp_path / "x"):
        back = TimeSeries.read(p)
        assert back.units["f_N"] == "N" and back.metadata["rig_hash"] == "abc"
        assert list(back.channels) == ["time_s", "f_N"]


def test_atomic_write_leaves_a_readable_file_and_no_temporary(tmp_path):
    from relev.model.output import atomic_write

    def fail(f):
        f.write(b"half")
        raise OSError("disk full")

    p = atomic_write(tmp_path / "a.json", lambda f: f.write(b"{}"))
    assert p.read_bytes() == b"{}" and p.stat().st_mode & 0o777 == 0o644
    with pytest.raises(OSError, match="disk full"):
        atomic_write(p, fail)
    assert p.read_bytes() == b"{}" and [q.name for q in tmp_path.iterdir()] == ["a.json"]
