"""The paper's strategies: TDB follow-the-rotor and synchronous AMB compensation."""

from __future__ import annotations

import numpy as np
import pytest

from relev.analysis.strategies import influence_coefficients, synchronous_compensation, tdb_follow
from relev.model.simulation.inputs import Disturbance, SimSetup, SpeedProfile
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.unbalance import Unbalance

QUIET = SimOptions(progress=False, energy_audit="off")


def ub_all(rig, m):
    return Unbalance.on_disks(rig, {d.name: m for d in rig.disks})


def test_follow_moves_the_tdb_along_the_rotor_within_the_stroke(rig, sim_model):
    setup = SimSetup(0.15, SpeedProfile.constant(900.0), ub_all(rig, 5e-3), True, follow=[tdb_follow("A", 0.05)])
    res = simulate(sim_model, setup, QUIET)
    ch = res.channels
    late = res.time_s > 0.08
    dx, dy = ch["tdb_A_piston_demand_x_m"][late], ch["tdb_A_piston_demand_y_m"][late]
    rx, ry = ch["tdb_A_rotor_x_m"][late], ch["tdb_A_rotor_y_m"][late]
    assert np.hypot(dx, dy).max() <= rig.tdb.stroke_radial_m * (1 + 1e-9)
    cos = (dx * rx + dy * ry) / (np.hypot(dx, dy) * np.hypot(rx, ry))
    assert cos.min() > 0.999  # demand along the rotor displacement (one step of delay)
    # the passive TDB does not move
    assert np.abs(ch["tdb_B_piston_radius_m"]).max() == 0.0
    assert np.all(ch["tdb_A_piston_radius_m"][res.time_s < 0.05] == 0.0)


def test_synchronous_compensation_cancels_the_linear_tdb_response(rig, rotor):
    sub = ub_all(rig, 4e-3).subset(("disk2", "disk3"))
    w = 900.0
    sc = synchronous_compensation(rotor, rig, sub, w, 0.0, 1.0)
    assert sc.fraction == 1.0
    t_i, t_f, _ = influence_coefficients(rotor, rig, w)
    resid = t_i @ np.array(sc.coefficients_a) + t_f @ sub.phasor(rotor, w)
    assert np.abs(resid).max() < 1e-9 * np.abs(t_f @ sub.phasor(rotor, w)).max()


def test_synchronous_compensation_in_the_simulator(rig, rotor, sim_model):
    sub = ub_all(rig, 4e-3).subset(("disk2", "disk3"))
    w = 900.0
    sc = synchronous_compensation(rotor, rig, sub, w, 0.0, 1.0)
    base = simulate(sim_model, SimSetup(0.3, SpeedProfile.constant(w), sub, False), QUIET)
    comp = simulate(sim_model, SimSetup(0.3, SpeedProfile.constant(w), sub, False, inputs=[sc]), QUIET)
    late = base.time_s > 0.2
    r0 = base.channels["tdb_A_rotor_radius_m"][late].max()
    r1 = comp.channels["tdb_A_rotor_radius_m"][late].max()
    assert r1 < 0.05 * r0


def test_compensation_is_scaled_to_the_current_limit(rig, rotor):
    sub = ub_all(rig, 24e-3).subset(("disk2", "disk3"))
    sc = synchronous_compensation(rotor, rig, sub, 1170.0, 0.0, 1.0, max_current_fraction=0.6)
    assert sc.fraction < 1.0
    assert max(abs(c) for c in sc.coefficients_a) == pytest.approx(0.6 * rig.amb.bias_current_a)


@pytest.mark.parametrize("strategy,expect_free", [("none", False), ("staggered", True)])
def test_short_rub_case_outcome(rig, sim_model, strategy, expect_free):
    """22 g per disk at 1170 rad/s: the disturbance leaves a full rub; staggered TDB motion ends it."""
    follow = [] if strategy == "none" else [tdb_follow("A", 0.7), tdb_follow("B", 1.0)]
    setup = SimSetup(
        1.6,
        SpeedProfile.constant(1170.0),
        ub_all(rig, 22e-3),
        True,
        [Disturbance("disk2", 600.0, 0.2, 0.1, 90.0)],
        follow,
    )
    res = simulate(sim_model, setup, QUIET)
    assert res.status == "complete"
    assert res.contact_free_at_end is expect_free
    assert not res.contact_free_between(0.5, 0.7), "in rub before the strategy starts"
