"""TDB-only schedules: the demanded motion, its path through the simulator, and
what the study tells apart at 22 g and 24 g."""

from __future__ import annotations

import numpy as np
import pytest

from relev.analysis.tdb_schedule import ScheduleStart, TdbSchedule, schedule_family
from relev.analysis.tdb_schedules import run_schedules, stroke_scan
from relev.model.simulation.inputs import SimSetup, SpeedProfile
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.unbalance import Unbalance
from relev.ocp.case import load_case
from relev.ocp.start import case_rub

SPEED = 1170.0
REV = 2 * np.pi / SPEED


def test_stroke_demand_is_the_stroke_circle_then_a_linear_ramp(sim_model):
    axes = sim_model.axis_tdb
    s = TdbSchedule("stroke", ("B",), hold_revolutions=2, ramp_revolutions=4, phase_offset_deg=-75.0)
    t = np.linspace(0.0, 6 * REV, 601)
    per_axis = s.stroke_demand(t, ScheduleStart(SPEED, 2.1, {"A": 0.3, "B": 1.9}, 1e-4, axes, ["A", "B"]))
    assert np.all(per_axis[:, :2] == 0.0)
    xy = per_axis[:, 2:] @ axes  # p = sum_k p_k e_k, as the simulator adds them
    radius = np.hypot(xy[:, 0], xy[:, 1])
    hold = t < 2 * REV
    assert radius[hold] == pytest.approx(1e-4, rel=1e-12)
    assert radius[~hold] == pytest.approx(1e-4 * (1 - (t[~hold] - 2 * REV) / (4 * REV)), abs=1e-15)
    angle = np.angle((xy[hold, 0] + 1j * xy[hold, 1]) * np.exp(-1j * (SPEED * (2.1 + t[hold]) + 1.9 - np.deg2rad(75.0))))
    assert np.max(np.abs(angle)) < 1e-9


def test_the_simulated_piston_runs_the_demanded_circle_behind_its_lag(rig, sim_model):
    """From the contact-free orbit: the simulator's (x, y) demand is the
    schedule's, and the piston, a first-order lag at the actuator bandwidth,
    runs it at |H(j Omega)| of the stroke and atan(Omega / omega_p) behind."""
    ub = Unbalance.on_disks(rig, {"disk1": 5e-3})
    s = TdbSchedule("stroke", ("A",), hold_revolutions=12)
    _, inputs = s.inputs(ScheduleStart(SPEED, 0.0, {"A": 0.0, "B": 0.0}, rig.tdb.stroke_radial_m, sim_model.axis_tdb, ["A", "B"]))
    r = simulate(sim_model, SimSetup(12 * REV, SpeedProfile.constant(SPEED), ub, True, inputs=inputs), SimOptions(progress=False))
    t, c = r.time_s, r.channels
    late = (t > 6 * REV) & (t < 11.5 * REV)
    demand = c["tdb_A_piston_demand_x_m"][late] + 1j * c["tdb_A_piston_demand_y_m"][late]
    assert np.abs(demand) == pytest.approx(rig.tdb.stroke_radial_m, rel=2e-3)
    assert np.max(np.abs(np.angle(demand * np.exp(-1j * SPEED * t[late])))) < 0.02
    piston = c["tdb_A_piston_x_m"][late] + 1j * c["tdb_A_piston_y_m"][late]
    wp = 2 * np.pi * rig.tdb.actuator_bandwidth_hz
    h = 1.0 / (1.0 + 1j * SPEED / wp)
    assert np.mean(np.abs(piston)) == pytest.approx(abs(h) * rig.tdb.stroke_radial_m, rel=0.01)
    lag = np.angle(np.mean(piston * np.exp(-1j * SPEED * t[late])))
    assert lag == pytest.approx(np.angle(h), abs=0.02)
    assert np.all(c["tdb_B_piston_demand_x_m"] == 0.0)


def test_the_family_holds_both_kinds_for_the_first_tdb_and_for_all():
    fam = schedule_family(["A", "B"], "B")
    assert {s.tdbs for s in fam} == {("B",), ("A", "B")}
    stroke = [s for s in fam if s.kind == "stroke"]
    assert len(stroke) == 2 * 3 * 3 * 24 and {s.phase_offset_deg for s in stroke} == set(np.arange(-165.0, 181.0, 15.0))
    with pytest.raises(ValueError, match="kind"):
        TdbSchedule("push", ("A",), 3)


def test_at_22_g_following_with_both_tdbs_frees_the_rotor_and_with_the_rubbing_one_alone_not(rig, sim_model):
    """From the one-sided 22 g rub: both TDBs following for five revolutions
    free the rotor, the rubbing one alone for three leaves the rub (1 kN)."""
    case = load_case("m22g")
    rub = case_rub(case, rig, sim_model)
    rubbing = rub.rubbing
    assert len(rubbing) == 1  # a one-sided rub, at whichever TDB
    pair = [TdbSchedule("follow", tuple(rubbing), 3), TdbSchedule("follow", ("A", "B"), 5)]
    study = run_schedules(sim_model, rub.state, case.unbalance.unbalance(rig), case.speed_rad_s, pair, progress=False)
    alone, both = study.outcomes
    assert not alone.contact_free_at_end and alone.final_mean_contact_force_N > 500.0
    assert both.contact_free_at_end and both.final_mean_contact_force_N == 0.0
    assert both.last_contact_s is not None and both.last_contact_s < 5 * REV
    assert study.summary()["recovered"] == 1


def test_at_24_g_following_needs_more_than_the_rigs_stroke(rig, sim_model):
    """The 24 g rub state: both TDBs following for 30 revolutions leave the
    rub at the rig's 0.1 mm stroke and end it at 0.15 mm."""
    case = load_case("m24g_tdb")
    start = case_rub(case, rig, sim_model).state
    follow = [TdbSchedule("follow", ("A", "B"), 30)]
    scan = stroke_scan(
        rig,
        sim_model,
        start,
        case.unbalance.unbalance(rig),
        case.speed_rad_s,
        [1e-4, 1.5e-4],
        follow,
        progress=False,
    )
    small, large = scan.outcomes
    assert (small.stroke_m, large.stroke_m) == (1e-4, 1.5e-4)
    assert not small.contact_free_at_end and small.final_mean_contact_force_N > 500.0
    assert large.contact_free_at_end
    assert sim_model.rig.tdb.stroke_radial_m == 1e-4


def test_the_fastest_recovery_is_the_earliest_release_then_the_shortest_inputs():
    from relev.analysis.tdb_schedules import ScheduleOutcome, ScheduleStudy

    def outcome(hold, ramp, free, last, peak, kind="stroke"):
        return ScheduleOutcome(TdbSchedule(kind, ("A", "B"), hold, ramp), 1e-4, free, last, peak, 0.0, "complete")

    rows = [
        outcome(3, 0, False, 0.5, 900.0),  # never released
        outcome(30, 0, True, 0.014, 1300.0),
        outcome(10, 10, True, 0.014, 1300.0),  # same release, shorter inputs
        outcome(3, 50, True, 0.022, 1200.0),  # lower peak, later release
        outcome(1, 0, True, 0.001, 100.0, kind="follow"),  # not open-loop
    ]
    study = ScheduleStudy(rows, SPEED, 2.1, {"A": 0.0, "B": 0.0})
    assert study.fastest_recovery() is rows[2]
    assert study.summary()["lowest_peak_recovered"]["hold_revolutions"] == 1
    assert ScheduleStudy(rows[:1], SPEED, 2.1, {}).fastest_recovery() is None


def test_an_exported_stroke_schedule_replays_as_the_schedule_itself(rig, sim_model, tmp_path):
    """The trajectory file of a stroke schedule, read back, drives the
    simulator exactly as the schedule's own inputs do from the same start."""
    from relev.analysis.tdb_schedules import ScheduleOutcome, ScheduleStudy
    from relev.model.trajectory import InputTrajectory

    ub = Unbalance.on_disks(rig, {"disk1": 5e-3})
    free = simulate(sim_model, SimSetup(3 * REV, SpeedProfile.constant(SPEED), ub, True), SimOptions(progress=False))
    start = free.final_state
    s = TdbSchedule("stroke", ("A", "B"), hold_revolutions=2, ramp_revolutions=2, phase_offset_deg=-75.0)
    study = ScheduleStudy(
        [ScheduleOutcome(s, 1e-4, True, None, 0.0, 0.0, "complete")], SPEED, float(start.t_s), {"A": 0.4, "B": 1.9}
    )
    path = study.trajectory(study.outcomes[0], sim_model, {"case": "demo"}).write(tmp_path / "s", rig, formats=("npz",))[0]
    back = InputTrajectory.read(path, rig)
    assert back.metadata["time_origin_s"] == pytest.approx(float(start.t_s)) and back.metadata["case"] == "demo"
    _, own = s.inputs(ScheduleStart(SPEED, float(start.t_s), study.phases_rad, 1e-4, sim_model.axis_tdb, sim_model.tdb_names))
    runs = [
        simulate(
            sim_model,
            SimSetup(5 * REV, SpeedProfile.constant(SPEED), ub, True, inputs=i),
            SimOptions(progress=False),
            state=start,
        )
        for i in (own, [back.to_table()])
    ]
    for ch in ("tdb_A_piston_demand_x_m", "tdb_B_piston_demand_y_m", "tdb_B_piston_x_m", "tdb_A_rotor_x_m"):
        assert np.max(np.abs(runs[0].channels[ch] - runs[1].channels[ch])) < 1e-12, ch
    assert np.max(np.abs(runs[0].channels["tdb_B_piston_demand_x_m"])) > 0.9e-4
    with pytest.raises(ValueError, match="open-loop"):
        study.trajectory(ScheduleOutcome(TdbSchedule("follow", ("A",), 3), 1e-4, True, None, 0.0, 0.0, "complete"), sim_model, {})
