"""AMB force law, linearisation, the designed loop and its verification."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from relev.analysis.amb_design import controller_tf, design_controller
from relev.analysis.amb_loop import analyse_amb_loop, iso_zone
from relev.model.amb import axis_force, axis_vectors, capacity_n, linearisation
from relev.model.controller import bearing_impedance, controller_frequency_response


def test_linearisation_matches_reference_values(rig):
    ki, kx = linearisation(rig.amb)
    assert ki == pytest.approx(134.6, rel=2e-3)
    assert kx == pytest.approx(6.25e5, rel=2e-3)
    assert capacity_n(rig.amb) == pytest.approx(500.0, rel=1e-2)


@settings(max_examples=50, deadline=None)
@given(q=st.floats(-0.5e-3, 0.5e-3), i=st.floats(-3.0, 3.0))
def test_force_law_derivatives_are_the_linearisation_at_the_centre(rig, q, i):
    amb = rig.amb
    ki, kx = linearisation(amb)
    d = 1e-9
    # at the centre, finite differences give (ki, kx)
    assert (axis_force(amb, d, 0.0) - axis_force(amb, -d, 0.0)) / (2 * d) == pytest.approx(kx, rel=1e-5)
    assert (axis_force(amb, 0.0, 1e-6) - axis_force(amb, 0.0, -1e-6)) / 2e-6 == pytest.approx(ki, rel=1e-6)
    # odd symmetry of the opposing coil pair
    assert axis_force(amb, -q, -i) == pytest.approx(-axis_force(amb, q, i), rel=1e-12, abs=1e-12)


def test_current_saturates_at_bias(rig):
    amb = rig.amb
    i0 = amb.bias_current_a
    assert axis_force(amb, 1e-4, 10.0) == pytest.approx(axis_force(amb, 1e-4, i0))
    assert axis_force(amb, 0.0, i0) == pytest.approx(500.0, rel=1e-2)


def test_axes_are_orthonormal_at_45_degrees(rig):
    e = axis_vectors(rig.amb)
    assert np.allclose(e @ e.T, np.eye(2))
    assert np.allclose(np.abs(e), np.sqrt(0.5))


def test_design_meets_k_me_and_c_me_at_840(rig):
    ki, kx = linearisation(rig.amb)
    g = design_controller(rig)
    h = bearing_impedance(rig.amb, g, np.array([840.0]), ki, kx)[0]
    assert h.real == pytest.approx(6e5, rel=0.05)
    assert h.imag / 840.0 == pytest.approx(1760.0, rel=0.05)


def test_stored_gains_are_the_designed_ones(rig):
    g = design_controller(rig)
    s = rig.controller
    assert s.proportional_a_m == pytest.approx(g.proportional_a_m, rel=1e-4)
    assert s.integral_a_m_s == pytest.approx(g.integral_a_m_s, rel=1e-4)
    assert s.derivative_a_s_m == pytest.approx(g.derivative_a_s_m, rel=1e-4)


def test_state_space_controller_equals_the_control_transfer_function(rig):
    w = np.geomspace(10, 1e5, 50)
    assert np.allclose(controller_frequency_response(rig.controller, w), controller_tf(rig.controller)(1j * w), rtol=1e-8)


def test_iso_zones():
    assert [iso_zone(x) for x in (2.0, 3.5, 4.5, 6.0)] == ["A", "B", "C", "D"]


@pytest.fixture(scope="module")
def loop(rig, rotor):
    return analyse_amb_loop(rig, rotor, margin_speeds=(0.0, 3000.0), stability_speeds=np.linspace(0, 3000, 7))


def test_closed_loop_is_stable_on_the_flexible_rotor_over_the_speed_range(loop):
    assert loop.stable
    assert all(p.max_real_part_per_s < 0 for p in loop.stability)
    assert min(p.min_damping_ratio for p in loop.stability) > 0


def test_every_axis_is_in_iso_zone_a(loop):
    assert len({m.axis for m in loop.margins}) == 4
    assert all(m.iso_zone == "A" and m.peak_sensitivity < 3.0 for m in loop.margins)
    assert all(m.phase_margin_deg > 25 for m in loop.margins)
