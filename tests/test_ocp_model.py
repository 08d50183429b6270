"""The OCP model: the designed loop, the FOH transition, the contact grid, reduced vs full, the integral wind-up."""

from __future__ import annotations

import numpy as np
import pytest

from relev.model.linear_system import controlled_system
from relev.ocp.dynamics import N_W, W_CURRENT, build_ocp_model


@pytest.fixture(scope="module")
def om(rig, rotor):
    return build_ocp_model(rig, rotor, 1170.0, {d.name: 22e-3 for d in rig.disks})


def test_linear_part_closes_into_the_designed_loop(rig, om):
    """With the saturation in its linear range the OCP model is the controlled system."""
    a = om.A.copy()
    a += om.B[:, W_CURRENT : W_CURRENT + 4] @ om.command
    # the unbalance oscillator (+-j Omega) is not part of the loop; the TDB and
    # piston modes lie above 5000 rad/s
    keep = [i for i in range(om.n_x) if not om.i_osc.start <= i < om.i_osc.stop]
    ev = np.sort_complex(np.linalg.eigvals(a[np.ix_(keep, keep)]))
    ref = np.sort_complex(np.linalg.eigvals(controlled_system(om.reduced, rig).A(1170.0)))
    ev = ev[np.abs(ev) < 4000]
    ref = ref[np.abs(ref) < 4000]
    assert len(ev) == len(ref)
    assert np.max(np.abs(ev - ref) / np.abs(ref)) < 1e-6


def test_first_order_hold_is_exact_for_ramps(om):
    """A ramp input is represented exactly by the FOH transition."""
    import scipy.integrate as si

    h = 2e-4
    phi, g0, g1 = om.discretise(h)
    x0 = np.zeros(om.n_x)
    x0[om.i_osc] = [1.0, 0.0]
    w0 = np.zeros(N_W)
    w1 = np.zeros(N_W)
    w0[4], w1[4] = 0.0, 5e-5  # a piston demand ramp
    x1 = phi @ x0 + g0 @ w0 + g1 @ w1
    sol = si.solve_ivp(
        lambda t, x: om.A @ x + om.B @ (w0 + (w1 - w0) * t / h), (0, h), x0, method="DOP853", rtol=1e-12, atol=1e-18
    )
    ref = sol.y[:, -1]
    assert np.allclose(x1, ref, rtol=1e-6, atol=1e-9 * np.abs(ref).max())


def test_modal_form_reproduces_the_transition(om):
    v, phi_m, _g0m, _g1m, vinv, d = om.modal_discretisation(3e-4)
    phi, _g0, _g1 = om.discretise(3e-4)
    assert np.abs(v @ phi_m @ vinv - phi).max() < 1e-9 * np.abs(phi).max()
    assert np.count_nonzero(phi_m) < 4 * om.n_x  # block diagonal
    assert np.allclose(d, 0.0)


def test_contact_needs_the_fine_grid(rub_setup):
    """The OCP's own discrete model, run forward from the 22 g rub with no
    inputs: at the contact window's 96 intervals per revolution it keeps the
    rub the full simulator keeps (force over three revolutions), converged in
    the step; at the outer 12 per revolution and at 24 it makes impacts 2.8 and
    4.4 times the rub's peak, and at 48 its steps do not converge."""
    from relev.ocp.forward import run_model

    su = rub_setup
    case = su.case
    span = 3 * case.revolution_s
    full = su.zero_input_run
    t = full.time_s - su.t0_s
    ref = full.channels["tdb_B_contact_force_N"][(t >= 0) & (t <= span)]

    def run(per_rev: int):
        return run_model(su.model, su.x_init, np.linspace(0.0, span, 3 * per_rev + 1))

    fine, finer = run(96), run(192)
    assert fine.converged.all() and finer.converged.all()
    assert fine.lam_n[1].mean() == pytest.approx(ref.mean(), rel=0.02)
    assert fine.lam_n[1].max() == pytest.approx(ref.max(), rel=0.05)
    assert fine.lam_n[1].mean() == pytest.approx(finer.lam_n[1].mean(), rel=0.005)
    for coarse in (12, 24, 48):
        r = run(coarse)
        assert not r.converged.all() or r.lam_n.max() > 2.5 * ref.max()


def test_reduced_model_follows_the_full_one_without_contact(rig, rotor, sim_model, rub_setup):
    """From the contact-free orbit, a 1.5 ms, 0.5 A current pulse on two AMB
    axes: the OCP's reduced model (with the rotor's weight, which the AMB
    integrators carry) and the full FE simulator agree at the AMBs to 1 um
    over 20 ms, for an orbit of about 90 um."""
    from relev.model.simulation.inputs import SimSetup, SpeedProfile, TimeTable
    from relev.model.simulation.runner import SimOptions, simulate
    from relev.ocp.dynamics import state_from_simulation
    from relev.ocp.forward import run_model

    su = rub_setup
    case, om, orb = su.case, su.model, su.orbit_state
    span = 0.02
    tt = np.linspace(0.0, span, 401)
    cur = np.zeros((len(tt), 4))
    pulse = (tt > 0.001) & (tt < 0.0025)
    cur[pulse, 0], cur[pulse, 3] = 0.5, -0.5
    table = TimeTable(tt, cur, np.zeros((len(tt), 4)), float(orb.t_s))
    setup = SimSetup(span, SpeedProfile.constant(case.speed_rad_s), case.unbalance.unbalance(rig), True, inputs=[table])
    full = simulate(sim_model, setup, SimOptions(progress=False), orb)
    x0 = state_from_simulation(om, orb, rotor.n_dof, case.speed_rad_s * float(orb.t_s))
    model = run_model(om, x0, np.linspace(0.0, span, 2001), lambda t: np.r_[[np.interp(t, tt, c) for c in cur.T], np.zeros(4)])
    t = full.time_s - float(orb.t_s)
    disp = om.amb_axis @ model.x
    for k, name in enumerate(("A+45", "A-45", "B+45", "B-45")):
        ref = full.channels[f"amb_{name}_displacement_m"]
        assert np.abs(ref).max() > 50e-6
        assert np.abs(np.interp(t, model.times_s, disp[k]) - ref).max() < 1e-6, name


def test_integral_wind_up_moves_the_orbit_for_longer_than_a_horizon(rig, sim_model, rub_setup):
    """Why the terminal condition bounds the AMB integrals: from the 22 g
    contact-free orbit with the integrals of AMB-B's axes wound up, as a rub
    winds them (a current offset, nothing else changed), the rotor at TDB-B
    leaves the orbit by tens of micrometres, and eight revolutions later (a
    whole horizon of the 24 g case) it is still more than half as far off:
    the integral is the loop's slowest state. The drift is linear in the
    wind-up, so a bound on the current bounds it."""
    from relev.model.controller import INTEGRAL_STATE
    from relev.model.simulation.inputs import SimSetup, SpeedProfile
    from relev.model.simulation.runner import SimOptions, simulate
    from relev.ocp.recover import integral_current_offset

    case, orbit = rub_setup.case, rub_setup.orbit_state
    setup = SimSetup(0.06, SpeedProfile.constant(case.speed_rad_s), case.unbalance.unbalance(rig), True)
    opt = SimOptions(progress=False)
    ref = simulate(sim_model, setup, opt, orbit)
    rev = np.floor((ref.time_s - ref.time_s[0]) / case.revolution_s)
    peak, ninth = {}, {}
    for d_i in (0.05, 0.1):
        wound = orbit.copy()
        wound.ctrl_z[2:, INTEGRAL_STATE] -= d_i / rig.controller.integral_a_m_s
        assert integral_current_offset(wound, orbit, rub_setup.model) == pytest.approx([0, 0, d_i, d_i], abs=1e-12)
        r = simulate(sim_model, setup, opt, wound)
        dev = np.abs(r.channels["tdb_B_rotor_radius_m"] - ref.channels["tdb_B_rotor_radius_m"])
        peak[d_i], ninth[d_i] = dev.max(), dev[rev == 8].max()
    assert peak[0.1] > 20e-6 and ninth[0.1] > 0.5 * peak[0.1], (peak, ninth)
    assert peak[0.05] == pytest.approx(0.5 * peak[0.1], rel=0.05), peak
