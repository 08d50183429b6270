"""The closed loop as a ``control`` system, and the analyses that run through it."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from relev.analysis.campbell import TRACKING_CUTOFF_RAD_S, _listing_order, campbell
from relev.analysis.closed_loop import closed_loop, closed_loop_over_speed, force_inputs
from relev.analysis.unbalance_response import bands_above, disk_forces, figure2_cases, unbalance_response
from relev.model.linear_system import controlled_system, equivalent_bearing_system, orbit_semi_major
from relev.model.unbalance import Unbalance

LINEAR = {"controller": controlled_system, "equivalent": equivalent_bearing_system}


def _pole_mismatch(poles: np.ndarray, reference: np.ndarray) -> float:
    """Largest relative distance of one-to-one matched eigenvalues."""
    rows, cols = linear_sum_assignment(np.abs(poles[:, None] - reference[None, :]))
    return float(np.max(np.abs(poles[rows] - reference[cols]) / np.abs(reference[cols])))


def test_signals_are_named(rig, rotor):
    cl = closed_loop(rotor, rig, 840.0)
    assert isinstance(cl, ct.StateSpace)
    axes = ["A_p45", "A_m45", "B_p45", "B_m45"]
    disks = ["disk1_fx", "disk1_fy", "disk2_fx", "disk2_fy", "disk3_fx", "disk3_fy"]
    assert cl.input_labels == disks + [f"current_cmd_{a}" for a in axes]
    tdbs = ["tdb_A_x", "tdb_A_y", "tdb_B_x", "tdb_B_y"]
    assert cl.output_labels == tdbs + [f"amb_{a}" for a in axes] + [f"current_{a}" for a in axes]
    for block in ("rotor", "actuator", "sensor_filter_A_p45", "controller_B_m45"):
        assert any(s.startswith(block + "_") for s in cl.state_labels), block
    eq = closed_loop(rotor, rig, 840.0, bearing="equivalent")
    assert eq.input_labels == disks and eq.output_labels == tdbs + [f"amb_{a}" for a in axes]


def test_commanded_current_reaches_the_coil_through_the_actuator_lag(rig, rotor):
    cl = closed_loop(rotor, rig, 0.0)
    # the commanded current enters after the controller: at very high frequency
    # only the actuator lag remains between command and coil current
    w = 1e6
    wa = 2 * np.pi * rig.amb.actuator_bandwidth_hz
    g = cl(1j * w)[cl.find_output("current_A_p45"), cl.find_input("current_cmd_A_p45")]
    assert g == pytest.approx(wa / (1j * w + wa), rel=1e-3)


@pytest.mark.parametrize("bearing", ["controller", "equivalent"])
@pytest.mark.parametrize("speed", [0.0, 840.0, 3000.0])
def test_poles_are_the_eigenvalues_of_the_linear_system(rig, rotor, bearing, speed):
    poles = closed_loop_over_speed(rotor, rig, bearing).at(speed).poles()
    reference = np.linalg.eigvals(LINEAR[bearing](rotor, rig).A(speed))
    assert _pole_mismatch(poles, reference) < 1e-6


def test_a_changed_bearing_stiffness_is_seen_in_the_poles(rig, rotor):
    poles = closed_loop(rotor, rig, 840.0, bearing="equivalent").poles()
    stiffer = equivalent_bearing_system(rotor, rig, stiffness_n_m=1.001 * rig.amb.equivalent_stiffness_n_m)
    assert _pole_mismatch(poles, np.linalg.eigvals(stiffer.A(840.0))) > 1e-5


def test_unknown_bearing_and_station_are_refused(rig, rotor):
    with pytest.raises(ValueError, match="bearing"):
        closed_loop(rotor, rig, 0.0, bearing="journal")
    with pytest.raises(ValueError, match="stations"):
        unbalance_response(rotor, rig, figure2_cases(rig)[:1], [800.0], stations=("disk1",))


@pytest.fixture(scope="module")
def campbells(rig, rotor):
    """Both paths over 0-1000 rad/s: rigid-body and first flexural criticals."""
    speeds = np.linspace(0.0, 1000.0, 11)
    out = {}
    for bearing, make in LINEAR.items():
        out[bearing] = (
            campbell(closed_loop_over_speed(rotor, rig, bearing), rotor.nodes_m, speeds),
            campbell(make(rotor, rig), rotor.nodes_m, speeds),
        )
    return out


@pytest.mark.parametrize("bearing", ["controller", "equivalent"])
def test_critical_speeds_equal_the_numpy_path(campbells, bearing):
    new, old = campbells[bearing]
    assert [(c.kind, c.index, c.whirl) for c in new.critical_speeds] == [(c.kind, c.index, c.whirl) for c in old.critical_speeds]
    assert [c.kind for c in new.critical_speeds] == ["rigid", "rigid", "flexural"]
    for a, b in zip(new.critical_speeds, old.critical_speeds):
        assert a.speed_rad_s == pytest.approx(b.speed_rad_s, rel=1e-6)
        assert a.log_dec == pytest.approx(b.log_dec, rel=1e-6)
    assert (new.whirl, new.kind) == (old.whirl, old.kind)
    np.testing.assert_allclose(new.frequencies_rad_s, old.frequencies_rad_s, rtol=1e-6)
    np.testing.assert_allclose(new.log_dec, old.log_dec, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("bearing", ["controller", "equivalent"])
def test_critical_speeds_are_fixed_points_of_an_independent_eigen_solve(rig, rotor, campbells, bearing):
    sys = LINEAR[bearing](rotor, rig)
    for c in campbells[bearing][0].critical_speeds:
        lam = np.linalg.eigvals(sys.A(c.speed_rad_s))
        near = lam[np.argmin(np.abs(lam.imag - c.speed_rad_s))]
        # the refinement stops within 1e-6 of Im(lambda) = Omega
        assert near.imag == pytest.approx(c.speed_rad_s, rel=2e-6)
        assert -2 * np.pi * near.real / near.imag == pytest.approx(c.log_dec, rel=1e-5)


def test_degenerate_pairs_are_listed_by_where_they_go():
    freqs = np.array([[10.0, 10.0 * (1 + 1e-12), 20.0], [10.5, 9.5, 20.0]])
    assert list(_listing_order(freqs)) == [1, 0, 2]


def test_disk_forces_are_the_unbalance_phasor(rig, rotor):
    ub = Unbalance.on_disks(rig, {"disk1": 13.5e-3, "disk3": 5e-3}, {"disk3": 90.0})
    maps = np.vstack([rotor.translation_map(d.name) for d in rig.disks])
    assert len(force_inputs(rig)) == maps.shape[0]
    np.testing.assert_allclose(maps.T @ disk_forces(rig, ub, 700.0), ub.phasor(rotor, 700.0), rtol=1e-14)


def _numpy_response(rotor, rig, bearing, cases, speeds):
    """Orbit radius from a solve on the LinearSystem matrices, without control."""
    sys = LINEAR[bearing](rotor, rig)
    out = {(c.name, st): np.zeros(len(speeds)) for c in cases for st in ("tdb_A", "tdb_B")}
    for k, w in enumerate(speeds):
        q = sys.displacement_response(w, w, np.column_stack([c.unbalance.phasor(rotor, w) for c in cases]))
        for st in ("tdb_A", "tdb_B"):
            uv = rotor.translation_map(st) @ q
            for c, r in zip(cases, orbit_semi_major(uv[0], uv[1])):
                out[c.name, st][k] = r
    return out


@pytest.mark.parametrize("bearing", ["equivalent", "controller"])
def test_figure2_peaks_and_bands_equal_a_numpy_solve(rig, rotor, bearing):
    speeds = np.linspace(700.0, 1000.0, 61)
    cases = figure2_cases(rig)
    res = unbalance_response(rotor, rig, cases, speeds, bearing)
    ref = _numpy_response(rotor, rig, bearing, cases, speeds)
    clearance = rig.tdb.clearance_m
    for (case, st), a in ref.items():
        b = res.amplitude_m[case][st]
        np.testing.assert_allclose(b, a, rtol=1e-6)
        assert b.max() == pytest.approx(a.max(), rel=1e-6)
        assert np.argmax(b) == np.argmax(a)
        new, old = bands_above(speeds, b, clearance), bands_above(speeds, a, clearance)
        assert len(new) == len(old)
        np.testing.assert_allclose(np.ravel(new), np.ravel(old), rtol=1e-6)
    # the paper's case crosses the clearance inside the grid
    assert len(bands_above(speeds, res.amplitude_m["disk1-3"]["tdb_A"], clearance)) == 1


@pytest.mark.parametrize("bearing", ["controller", "equivalent"])
def test_a_truncation_above_every_mode_keeps_every_pole(rig, rotor, bearing):
    loop = closed_loop_over_speed(rotor, rig, bearing)
    whole = loop.truncated(np.inf)
    assert whole.n_states == loop.n_states and whole.at(1500.0).input_labels == loop.at(1500.0).input_labels
    # a similarity transform; a nearly defective real pair (-13.4 1/s) moves
    # by about sqrt(eps) relative
    assert _pole_mismatch(loop.at(1500.0).poles(), whole.at(1500.0).poles()) < 1e-7


@pytest.mark.parametrize("bearing", ["controller", "equivalent"])
def test_tracking_on_the_truncated_loop_finds_the_whole_loops_critical_speeds(rig, rotor, campbells, bearing):
    """The default tracks on the rotor modes below 50,000 rad/s; the whole
    loop tracked on all its states gives the same modes within 1e-4 and the
    same critical speeds within 1e-6 (both are refined on the whole loop)."""
    fast = campbells[bearing][0]
    loop = closed_loop_over_speed(rotor, rig, bearing)
    assert loop.truncated(TRACKING_CUTOFF_RAD_S).n_states < loop.n_states / 3
    whole = campbell(loop, rotor.nodes_m, fast.speeds_rad_s, tracking_cutoff_rad_s=None)
    assert (fast.whirl, fast.kind) == (whole.whirl, whole.kind)
    np.testing.assert_allclose(fast.frequencies_rad_s, whole.frequencies_rad_s, rtol=1e-4)
    np.testing.assert_allclose(fast.log_dec, whole.log_dec, rtol=2e-3, atol=1e-4)
    assert len(fast.critical_speeds) == len(whole.critical_speeds)
    for a, b in zip(fast.critical_speeds, whole.critical_speeds):
        assert a.speed_rad_s == pytest.approx(b.speed_rad_s, rel=1e-6)
