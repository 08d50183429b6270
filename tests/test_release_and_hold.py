"""The release-and-hold strategy: its balancing from the measured orbit, and its nominal recovery."""

from __future__ import annotations

import numpy as np
import pytest

from relev.analysis.release_and_hold import ReleaseAndHold, compensation_from_orbit, orbit_before_blow
from relev.analysis.strategies import synchronous_compensation
from relev.model.simulation.assembly import load_models
from relev.model.simulation.feedback import Sensors
from relev.model.simulation.inputs import SimSetup, SpeedProfile
from relev.model.simulation.rub import bring_into_rub
from relev.model.simulation.runner import SimOptions, simulate
from relev.ocp.case import load_case

OPT = SimOptions(progress=False, energy_audit="off")


@pytest.fixture(scope="module")
def m22g():
    rig, rotor, sm = load_models(None)
    case = load_case("m22g", rig)
    ub = case.unbalance.unbalance(rig)
    speed = SpeedProfile.constant(case.speed_rad_s)
    into = bring_into_rub(sm, ub, speed, case.disturbance, case.settle_s, OPT)
    assert into.in_rub
    return rig, rotor, sm, case, ub, speed, into


def test_the_orbit_before_the_blow_gives_the_model_balancing_currents(m22g):
    """Read with 1 um of probe noise, the contact-free orbit before the blow
    gives the currents that the linear model computes from the true
    unbalance, within 1 %: the orbit there is linear."""
    rig, rotor, _, case, ub, speed, into = m22g
    run = into.run
    blow = case.disturbance.start_s
    orbit = orbit_before_blow(run, speed.angle(run.time_s), blow - 0.15, blow, 1e-6, np.random.default_rng(0))
    measured = compensation_from_orbit(rotor, rig, case.speed_rad_s, orbit, max_current_fraction=10.0)
    exact = synchronous_compensation(rotor, rig, ub, case.speed_rad_s, 0.0, 1.0, max_current_fraction=10.0)
    exact = np.array(exact.coefficients_a)
    assert np.max(np.abs(measured - exact)) < 0.01 * np.max(np.abs(exact))
    # limited to 0.6 of the bias current, as the strategy uses them
    limited = compensation_from_orbit(rotor, rig, case.speed_rad_s, orbit)
    assert np.max(np.abs(limited)) == pytest.approx(0.6 * rig.amb.bias_current_a)


@pytest.mark.slow
def test_release_and_hold_recovers_the_nominal_rub_below_the_paper_peak(m22g):
    """On the nominal 22 g rub with 1 um of sensor noise the strategy
    releases, withdraws its currents and stops; the rotor then stays
    contact-free for 0.5 s, and the peak is under half the paper's
    strategies' 4.56 kN from the same state."""
    rig, rotor, sm, case, ub, speed, into = m22g
    run = into.run
    blow = case.disturbance.start_s
    orbit = orbit_before_blow(run, speed.angle(run.time_s), blow - 0.15, blow, 1e-6, np.random.default_rng(0))
    st = run.final_state
    strategy = ReleaseAndHold(compensation_from_orbit(rotor, rig, case.speed_rad_s, orbit), float(st.t_s))
    res = simulate(sm, SimSetup(2.0, speed, ub, True, strategies=[strategy], sensors=Sensors(1e-6, seed=1)), OPT, st)
    assert strategy.phase == "done" and strategy.stopped_s < float(st.t_s) + 1.5
    assert res.contact_free_between(strategy.stopped_s, strategy.stopped_s + 0.5)
    assert res.peak_contact_force_N < 0.5 * 4561.0
    # after it stops it commands nothing
    t = res.channels["time_s"]
    after = t > strategy.stopped_s + 1e-3
    assert np.all(res.channels["amb_A+45_input_A"][after] == 0.0)
