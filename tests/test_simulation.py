"""High-fidelity simulator: linear agreement, energy balance, convergence, failure handling."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from relev.model.linear_system import orbit_semi_major, synchronous_response
from relev.model.reduction import reduce_rotor
from relev.model.simulation.assembly import build_sim_model
from relev.model.simulation.inputs import Disturbance, SimSetup, SpeedProfile
from relev.model.simulation.kernel_layout import SAMPLED_LONG_STEP_EVERY
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.unbalance import Unbalance

QUIET = dict(progress=False)
RUB_SPEED = 1170.0
RUB_MASS = 22e-3


def all_disks(rig, mass):
    return Unbalance.on_disks(rig, {d.name: mass for d in rig.disks})


@pytest.mark.parametrize("speed", [600.0, 840.0, 1000.0])
def test_small_orbit_matches_the_linear_steady_response(rig, rotor, sim_model, speed):
    """The paper's own check: nonlinear AMB law at small amplitude vs the linearised loop."""
    ub = all_disks(rig, 1e-3)
    res = simulate(sim_model, SimSetup(0.25, SpeedProfile.constant(speed), ub, gravity=False), SimOptions(**QUIET))
    late = res.time_s > 0.15
    sim = res.channels["tdb_A_rotor_radius_m"][late].max()
    q = synchronous_response(rotor, rig, speed, ub.phasor(rotor, speed), "controller")
    lin = orbit_semi_major(*(rotor.translation_map("tdb_A") @ q))
    assert sim == pytest.approx(lin, rel=0.01)
    assert res.contact_free_at_end


def test_gravity_is_held_by_the_integral_action(rig, sim_model):
    res = simulate(sim_model, SimSetup(0.3, SpeedProfile.constant(0.0), all_disks(rig, 0.0), gravity=True), SimOptions(**QUIET))
    for ax in sim_model.axis_names:
        assert abs(res.channels[f"amb_{ax}_displacement_m"][-1]) < 1e-7
    # the bearings carry the weight: mean current about m g / (2 sqrt 2 ki)
    assert np.mean([res.channels[f"amb_{a}_current_A"][-1] for a in sim_model.axis_names]) > 0.2


@pytest.fixture(scope="module")
def rub_runs(rig, sim_model):
    """The steady full-rub case at two step sizes."""
    out = {}
    for h in (1e-5, 5e-6):
        setup = SimSetup(
            1.3,
            SpeedProfile.constant(RUB_SPEED),
            all_disks(rig, RUB_MASS),
            True,
            [Disturbance("disk2", 600.0, 0.2, 0.1, 90.0)],
        )
        out[h] = simulate(sim_model, setup, SimOptions(step_s=h, **QUIET))
    return out


def rubbing(res, t0):
    fr = {n: np.mean(res.channels[f"tdb_{n}_contact_force_N"][res.time_s > t0] > 0) for n in res.tdb_names}
    return max(fr, key=fr.get), fr


def test_disturbance_leaves_a_steady_full_rub(rub_runs):
    res = rub_runs[1e-5]
    name, fr = rubbing(res, 1.0)
    assert not res.contact_free_at_end
    assert fr[name] > 0.99, fr
    lam = res.channels[f"tdb_{name}_contact_force_N"][res.time_s > 1.0]
    assert 700 < lam.mean() < 1600


def test_energy_balance_of_a_rub_case(rub_runs):
    e = rub_runs[1e-5].energy
    assert e["relative_residual"] < 0.01
    # the discrete normal-contact work and the closed-form Hertz energy agree
    assert e["normal_contact_work_J"] == pytest.approx(-e["hertz_energy_change_J"], abs=0.01 * e["gross_throughput_J"])


def test_steady_rub_radius_converges_in_step(rub_runs):
    radii = []
    for res in rub_runs.values():
        name, _ = rubbing(res, 1.0)
        radii.append(res.channels[f"tdb_{name}_rotor_radius_m"][res.time_s > 1.0].mean())
    assert radii[0] == pytest.approx(radii[1], rel=0.005)


def test_first_impact_peak_force_converges_in_step(rig, sim_model):
    peaks = []
    for h in (1e-5, 5e-6):
        setup = SimSetup(
            0.208,
            SpeedProfile.constant(RUB_SPEED),
            all_disks(rig, RUB_MASS),
            True,
            [Disturbance("disk2", 600.0, 0.2, 0.1, 90.0)],
        )
        res = simulate(sim_model, setup, SimOptions(step_s=h, record_every=1, **QUIET))
        lam = res.channels["tdb_A_contact_force_N"]
        on = np.nonzero(lam > 0)[0]
        end = on[0] + np.argmax(lam[on[0] :] == 0)
        peaks.append(lam[on[0] : end].max())
        # the kernel's own first-episode peak is that of the per-step record
        assert res.contact_stats["A"]["first_contact_peak_force_N"] == peaks[-1]
    assert peaks[0] == pytest.approx(peaks[1], rel=0.01)


def test_divergence_stops_the_run_and_keeps_a_partial_result(rig, sim_model):
    # a 3 kN blow on Disk 2 bends the rotor into the AMB gap
    setup = SimSetup(
        0.3, SpeedProfile.constant(900.0), all_disks(rig, 5e-3), True, [Disturbance("disk2", 3000.0, 0.1, 0.05, 90.0)]
    )
    res = simulate(sim_model, setup, SimOptions(**QUIET))
    assert res.partial and res.status == "partial"
    assert "AMB" in res.message
    assert 0.1 < res.simulated_time_s < 0.3
    assert len(res.time_s) > 900 and not res.contact_free_at_end


def test_non_finite_state_is_detected(rig, sim_model):
    from relev.model.simulation.inputs import TimeTable

    t = np.array([0.0, 0.05, 0.1])
    bad = TimeTable(t, amb=np.array([[0.0] * 4, [np.nan] * 4, [0.0] * 4]))
    setup = SimSetup(0.1, SpeedProfile.constant(500.0), all_disks(rig, 1e-3), True, inputs=[bad])
    res = simulate(sim_model, setup, SimOptions(**QUIET))
    assert res.partial
    assert "NaN" in res.message or "did not converge" in res.message


def test_reduced_model_option_agrees_at_small_amplitude(rig, rotor, sim_model):
    red = build_sim_model(rig, reduce_rotor(rotor, rig))
    ub = all_disks(rig, 2e-3)
    setup = SimSetup(0.15, SpeedProfile.constant(900.0), ub, gravity=True)
    a = simulate(sim_model, setup, SimOptions(**QUIET))
    b = simulate(red, setup, SimOptions(**QUIET))
    ra = a.channels["tdb_B_rotor_radius_m"][a.time_s > 0.1]
    rb = b.channels["tdb_B_rotor_radius_m"][b.time_s > 0.1]
    assert rb.max() == pytest.approx(ra.max(), rel=0.01)


def test_run_up_uses_the_omega_dot_term(rig, sim_model):
    """On a ramp the unbalance force includes m e Omega' (eq. 3): check the energy input is consistent."""
    setup = SimSetup(0.2, SpeedProfile.ramp(0.0, 0.2, 300.0, 500.0), all_disks(rig, 5e-3), False)
    res = simulate(sim_model, setup, SimOptions(**QUIET))
    assert res.energy["relative_residual"] < 1e-6
    assert res.channels["speed_rad_s"][-1] == pytest.approx(500.0, rel=1e-3)


@pytest.fixture(scope="module")
def free_step_runs(rig, sim_model):
    """The 22 g blow into rub at a fixed 1e-5 s and with a 4e-5 s free step."""
    setup = SimSetup(
        0.5, SpeedProfile.constant(RUB_SPEED), all_disks(rig, RUB_MASS), True, [Disturbance("disk2", 600.0, 0.2, 0.1, 90.0)]
    )
    fixed = simulate(sim_model, setup, SimOptions(step_s=1e-5, record_every=20, **QUIET))
    free = simulate(sim_model, setup, SimOptions(step_s=1e-5, free_step_s=4e-5, record_every=20, **QUIET))
    return fixed, free


def test_the_free_step_is_taken_only_clear_of_contact(free_step_runs):
    fixed, free = free_step_runs
    # 0.2 s contact-free before the blow at a quarter of the steps
    assert free.steps < fixed.steps - 0.75 * 0.2 / 1e-5 * 0.95
    for name, s in fixed.contact_stats.items():
        f = free.contact_stats[name]
        # the onset is found on the fine grid and the first impact is stepped at
        # 1e-5 s; the approach at 4e-5 s moves the impact by 0.7 % (3940 N
        # against 3913 N; benchmarks/simulator_accuracy.py compares both with 2.5e-6 s)
        assert f["first_contact_s"] == pytest.approx(s["first_contact_s"], abs=2e-5)
        assert f["first_contact_peak_force_N"] == pytest.approx(s["first_contact_peak_force_N"], rel=0.015)
    assert np.ptp(np.diff(free.time_s)) < 1e-12 and free.time_s[1] - free.time_s[0] == pytest.approx(2e-4)


def test_the_free_step_keeps_the_orbit_and_the_energy_balance(free_step_runs):
    fixed, free = free_step_runs
    before = fixed.time_s < 0.2
    for name in fixed.tdb_names:
        r = f"tdb_{name}_rotor_radius_m"
        assert free.channels[r][before].max() == pytest.approx(fixed.channels[r][before].max(), rel=2e-3)
    assert free.energy["relative_residual"] < 0.01


@pytest.fixture(scope="module")
def rub_step_runs(rig, sim_model):
    """The 22 g blow into a full rub at TDB-B at 5e-6 s with a 4e-5 s free step, without and
    with the adaptive scheme's 1.5e-5 s rub step, and 0.2 s more of that rub from the same state,
    without and with."""
    phases = {"disk1": 10.0, "disk2": 0.0, "disk3": -10.0}
    ub = Unbalance.on_disks(rig, {d: RUB_MASS for d in phases}, phases)
    speed = SpeedProfile.constant(RUB_SPEED)
    fine = SimOptions(step_s=5e-6, record_every=20, **QUIET).with_steps(4e-5)
    rub = SimOptions.adaptive(**QUIET)
    blow = SimSetup(0.6, speed, ub, True, [Disturbance("disk2", 600.0, 0.2, 0.1, 90.0)])
    runs = {"blow fine": simulate(sim_model, blow, fine), "blow rub": simulate(sim_model, blow, rub)}
    runs["blow rub, full audit"] = simulate(sim_model, blow, replace(rub, energy_audit="full"))
    state = runs["blow fine"].final_state
    for name, opts in (("fine", fine), ("rub", rub)):
        runs[name] = simulate(sim_model, SimSetup(0.2, speed, ub, True), opts, state=state)
    return runs


def test_the_rub_step_is_taken_in_a_sustained_contact_only(rub_step_runs):
    fine, rub = rub_step_runs["fine"], rub_step_runs["rub"]
    assert fine.contact_stats["B"]["contact_fraction"] == pytest.approx(1.0) and fine.contact_stats["A"]["last_contact_s"] is None
    # the held rub at three times the step, after the first 2 ms at 5e-6 s
    assert rub.steps < 0.4 * fine.steps
    # the step's error in the rub: force and radius
    for ch, rel in (("tdb_B_contact_force_N", 5e-3), ("tdb_B_rotor_radius_m", 5e-4)):
        assert rub.channels[ch].mean() == pytest.approx(fine.channels[ch].mean(), rel=rel)
    assert rub.energy["max_step_relative_residual"] < 1e-8
    assert np.ptp(np.diff(rub.time_s)) < 1e-12 and rub.time_s[1] - rub.time_s[0] == pytest.approx(1.2e-4)
    # the onset and the first impact are stepped at 5e-6 s with or without the rub step
    blow_fine, blow_rub = rub_step_runs["blow fine"], rub_step_runs["blow rub"]
    assert blow_rub.steps < blow_fine.steps
    for tdb, s in blow_fine.contact_stats.items():
        assert blow_rub.contact_stats[tdb]["first_contact_s"] == pytest.approx(s["first_contact_s"], abs=1e-12)
        assert blow_rub.contact_stats[tdb]["first_contact_peak_force_N"] == pytest.approx(
            s["first_contact_peak_force_N"], rel=1e-9
        )


def test_a_rub_stretch_ends_before_a_lift_off():
    """A TDB in contact whose penetration would be gone within four rub steps at the rotor's
    separation speed ends the rub stretch, so the lift-off itself is stepped at the contact step."""
    from relev.model.simulation.kernel_parts import contact_changed

    n_ax, n_tdb, clearance, h = 4, 2, 0.4e-3, 1.5e-5
    y = np.zeros(n_ax + 4 * n_tdb)
    yd = np.zeros_like(y)
    y[n_ax] = clearance + 1e-6  # TDB-A's rotor 1 um into its ring, TDB-B centred
    lam = np.array([500.0, 0.0])
    held = lam > 0.0

    def changed(speed_m_s: float) -> bool:
        yd[n_ax] = speed_m_s
        return contact_changed(y, yd, lam, held, n_ax, clearance, 50e-6, h)

    # 1 um left: separating at 20 mm/s it is gone in 3.3 rub steps, at 10 mm/s in 6.7
    assert changed(-0.02) and not changed(-0.01) and not changed(0.0) and not changed(0.05)


def test_the_sampled_audit_checks_recorded_steps_and_changes_nothing_else(rub_step_runs):
    """The adaptive scheme's sampled audit checks the energy identity of recorded steps alone
    (impacts and a rub among them): to rounding, where a missing or wrong work term would leave
    the size of that term. It checks each one where every step is taken and one in
    ``SAMPLED_LONG_STEP_EVERY`` of the free and rub steps. The run and the forces' work are the
    full audit's, bit for bit."""
    sampled, full = rub_step_runs["blow rub"], rub_step_runs["blow rub, full audit"]
    assert sampled.energy["audit"] == "sampled" and full.energy["audit"] == "full"
    rows = len(sampled.time_s)
    assert rows / SAMPLED_LONG_STEP_EVERY < sampled.energy["checked_steps"] < rows
    assert sampled.energy["max_step_relative_residual"] < 1e-8
    assert "relative_residual" not in sampled.energy and full.energy["relative_residual"] < 0.01
    assert all(np.array_equal(sampled.channels[k], full.channels[k]) for k in full.channels)
    works = ("unbalance_work_J", "disturbance_work_J", "amb_work_J", "friction_work_J", "normal_contact_work_J", "gravity_work_J")
    assert all(sampled.energy[k] == full.energy[k] for k in works)


def test_at_a_fixed_step_the_sampled_audit_checks_every_recorded_step(sim_model, rig):
    ub = Unbalance.on_disks(rig, {"disk2": 5e-3})
    run = simulate(sim_model, SimSetup(0.02, SpeedProfile.constant(1000.0), ub), SimOptions(energy_audit="sampled", **QUIET))
    assert run.energy["checked_steps"] == len(run.time_s) and run.energy["max_step_relative_residual"] < 1e-8


def test_the_angle_on_a_step_grid_is_the_general_integral_bit_for_bit():
    """A step grid after the speed profile's last knot takes a path without sorting; it gives
    the general path's values (here forced by a reversed grid) exactly, from the knot on and after it."""
    sp = SpeedProfile.ramp(0.5, 1.5, 100.0, 900.0)
    for t0 in (1.5, 1.6):
        t = t0 + 1e-5 * np.arange(401)
        assert np.array_equal(sp.angle(t), sp.angle(t[::-1])[::-1])
    # 0.5 s at 100 rad/s, the ramp's 1 s at a mean 500 rad/s, 0.5 s at 900 rad/s
    assert sp.angle(np.array([1.5, 2.0])) == pytest.approx([550.0, 1000.0], rel=1e-14)


def test_an_unknown_energy_audit_is_refused():
    with pytest.raises(ValueError, match="energy_audit"):
        SimOptions(energy_audit="partial")


def test_a_free_step_off_the_grid_is_refused():
    with pytest.raises(ValueError, match="whole multiple"):
        SimOptions(step_s=1e-5, free_step_s=2.5e-5).free_ratio()
    with pytest.raises(ValueError, match="record_every"):
        SimOptions(step_s=1e-5, free_step_s=4e-5, record_every=10).free_ratio()
    with pytest.raises(ValueError, match="rub_step_s"):
        SimOptions(step_s=1e-5, rub_step_s=1.5e-5).rub_ratio()


def test_the_follow_law_demands_the_rotor_position_at_the_step_end(sim_model):
    """A rotor moving at a constant velocity at each TDB: the follow law's demand for the end of a
    step is where the rotor is then. Taken at the step's start alone, it lags by one step, an
    error first order in the step (fig6's final rub force 0.42 % from its 2.5e-6 s value at the
    adaptive scheme's steps; benchmarks/simulator_accuracy.py)."""
    from relev.model.simulation.kernel_parts import piston_step

    n_ax, n_tdb, h = sim_model.n_axes, sim_model.n_tdb, 1e-5
    ny = n_ax + 4 * n_tdb
    y_old, yd_old = np.zeros(ny), np.zeros(ny)
    rotor = n_ax + 2 * np.arange(n_tdb)
    y_old[rotor], yd_old[rotor] = 1e-4, 0.02
    y_old[rotor + 1], yd_old[rotor + 1] = -5e-5, -0.01
    tdb = sim_model.rig.tdb
    wp = 2 * np.pi * tdb.actuator_bandwidth_hz
    coefficients = (1.0, 1.0, 0.0, tdb.support_stiffness_n_m, tdb.support_damping_n_s_m, wp, tdb.blocking_force_n)
    dem_new, pist_new, fat_new = (np.zeros(2 * n_tdb) for _ in range(3))
    piston, demand, p_ext = (np.zeros(2 * n_tdb) for _ in range(3))
    follow = np.ones(n_tdb)
    axes = sim_model.axis_tdb
    piston_step(follow, p_ext, y_old, yd_old, h, n_ax, piston, demand, axes, coefficients, dem_new, pist_new, fat_new)
    assert np.allclose(dem_new[0::2], 1e-4 + 0.02 * h, rtol=1e-12)
    assert np.allclose(dem_new[1::2], -5e-5 - 0.01 * h, rtol=1e-12)
