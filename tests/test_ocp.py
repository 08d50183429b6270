"""The recovery OCP: model consistency, the 22 g solve, export refusal, bad case files."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from relev.model.linear_system import controlled_system
from relev.ocp.case import CASE_DIR, available_cases, load_case
from relev.ocp.model import N_W, W_CURRENT, build_ocp_model
from relev.ocp.recover import NotConverged, Recovery, solve_case, trajectory_of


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


@pytest.fixture(scope="module")
def rub_setup(rig, rotor, sim_model):
    from relev.ocp.setup import prepare

    return prepare(load_case(CASE_DIR / "m22g.toml", rig), rig, rotor, sim_model)


def test_contact_needs_the_fine_grid(rub_setup):
    """The OCP's own discrete model, run forward from the 22 g rub with no
    inputs: at the contact window's 96 intervals per revolution it keeps the
    rub the full simulator keeps (force over three revolutions), converged in
    the step; at the outer 12 per revolution it makes impacts several times
    the rub's peak, and at 48 tens of kN."""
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
    for coarse in (12, 48):
        r = run(coarse)
        assert not r.converged.all() or r.lam_n.max() > 3 * ref.max()


def test_reduced_model_follows_the_full_one_without_contact(rig, rotor, sim_model, rub_setup):
    """From the contact-free orbit, a 1.5 ms, 0.5 A current pulse on two AMB
    axes: the OCP's reduced model (with the rotor's weight, which the AMB
    integrators carry) and the full FE simulator agree at the AMBs to 1 um
    over 20 ms, for an orbit of about 90 um."""
    from relev.model.simulation.inputs import SimSetup, SpeedProfile, TimeTable
    from relev.model.simulation.runner import SimOptions, simulate
    from relev.ocp.forward import run_model
    from relev.ocp.model import state_from_simulation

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


def test_initial_guess_is_consistent_between_the_nodes(rub_setup):
    """At the initial guess, the NLP's clearance checks between the nodes (a
    carried state plus the next node's inputs) equal the rotor's squared
    distance from each TDB centre at those instants, propagated from the node
    by the dense first-order hold, and the carried states have no defect."""
    import casadi as ca

    from relev.ocp.model import first_order_hold
    from relev.ocp.problem import DISP_SCALE_M, build_nlp
    from relev.ocp.recover import initial_guess

    su = rub_setup
    case, om = su.case, su.model
    nlp = build_nlp(case, om, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    z0 = initial_guess(nlp, su)
    lay = nlp.layout
    g = np.asarray(ca.Function("g", [nlp.nlp["x"]], [nlp.nlp["g"]])(z0)).ravel()
    x, lam, u = nlp.unscale(z0)
    y = om.output_map @ x
    w = np.column_stack([np.asarray(nlp.w_fn(y[:, k], lam[:, k], u[:, k])).ravel() for k in range(lay.n_nodes)])
    rel_map = (om.tdb_rotor - om.tdb_mass) / DISP_SCALE_M
    n_f = lay.n_sub // 4
    checks = nlp.row_group == "TDB clearance between the nodes"
    checked = sorted(set(nlp.row_node[checks]))
    # the checks (and the carried states they need) are where contact is forbidden, after the window
    assert checked == list(range(case.fine_intervals + 1, lay.n_nodes))
    assert lay.sub_nodes.sum() == len(checked) and not lay.sub_nodes[: case.fine_intervals + 1].any()
    for k in range(1, lay.n_nodes):
        defect = g[(nlp.row_group == "shooting defects") & (nlp.row_node == k)]
        assert len(defect) == lay.ns(k)
        assert np.abs(defect[lay.n_x :]).max() < 1e-9, k
        if k not in checked:
            continue
        path = g[checks & (nlp.row_node == k)]
        for i in range(n_f):
            phi, g0, g1 = first_order_hold(om.A, om.B, case.steps_s[k - 1], (i + 1) / (n_f + 1))
            rel = rel_map @ (phi @ x[:, k - 1] + g0 @ w[:, k - 1] + g1 @ w[:, k])
            want = [rel[0] ** 2 + rel[1] ** 2, rel[2] ** 2 + rel[3] ** 2]
            assert path[2 * i : 2 * i + 2] == pytest.approx(want, rel=1e-6), (k, i)


def test_rows_without_a_bound_are_left_out(rub_setup):
    """Every path row of the NLP has a bound; the ones without (the clearance
    checks inside the contact window, the first node's AMB limits) are not in
    it, and the structure the stage-wise solver gets adds up to the NLP."""
    from relev.ocp.problem import build_nlp

    su = rub_setup
    nlp = build_nlp(su.case, su.model, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    path = nlp.row_group != "shooting defects"
    assert np.all(np.isfinite(nlp.lbg[path]) | np.isfinite(nlp.ubg[path]))
    first = (nlp.row_node == 0) & path
    assert "AMB capacity" not in set(nlp.row_group[first]) and "contact gap" in set(nlp.row_group[first])
    window = (nlp.row_node < su.case.fine_intervals) & path
    assert "TDB clearance at the nodes" not in set(nlp.row_group[window])
    st = nlp.structure
    assert sum(st["nx"]) + sum(st["nu"]) == nlp.nlp["x"].numel()
    assert sum(st["ng"]) + sum(st["nx"][1:]) == nlp.nlp["g"].numel()


def test_approach_speed_rows_are_the_radial_speed_towards_each_ring(rub_setup, rig):
    """With an approach-speed limit, each node after the first gets one row
    per TDB. At the initial guess (the simulated rub) a row is the rotor's
    radial speed relative to the ring less the room over the braking time,
    and the speed is the time derivative of the relative radius along the
    guess (centred differences on the contact window's grid)."""
    import dataclasses

    import casadi as ca

    from relev.ocp.problem import APPROACH_SCALE_M_S, build_nlp
    from relev.ocp.recover import initial_guess

    su = rub_setup
    case = dataclasses.replace(su.case, max_approach_speed_m_s=0.1)
    om = su.model
    nlp = build_nlp(case, om, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    z0 = initial_guess(nlp, su)
    g = np.asarray(ca.Function("g", [nlp.nlp["x"]], [nlp.nlp["g"]])(z0)).ravel()
    rows = np.flatnonzero(nlp.row_group == "approach speed")
    # every node but the given first, where nothing bounds them
    assert len(rows) == 2 * (nlp.layout.n_nodes - 1) and np.all(nlp.row_node[rows] > 0)
    assert np.all(nlp.ubg[rows] == pytest.approx(0.1 / APPROACH_SCALE_M_S))
    x = nlp.unscale(z0)[0]
    rel = (om.tdb_rotor - om.tdb_mass) @ x
    vel = om.tdb_relative_velocity @ x
    r = np.hypot(rel[0::2], rel[1::2])
    speed = (rel[0::2] * vel[0::2] + rel[1::2] * vel[1::2]) / r
    room = rig.tdb.clearance_m - r
    room = 0.5 * (room + np.sqrt(room**2 + 1e-12))
    want = (speed - room / case.approach_braking_time_s) / APPROACH_SCALE_M_S
    got = g[rows].reshape(-1, 2).T
    assert got == pytest.approx(want[:, 1:], rel=1e-6, abs=1e-9)
    t = case.node_times_s
    fine = slice(1, case.fine_intervals)
    diff = (r[:, 2:] - r[:, :-2]) / (t[2:] - t[:-2])
    scale = np.abs(speed[:, fine]).max()
    assert scale > 1e-3  # the rub moves: the check is not on a rotor at rest
    # 0.7 % and 4.6 % of the largest speed on the 22 g guess; differences
    # across the guess's impacts, shorter than an interval, are not derivatives
    err = np.abs(diff[:, : case.fine_intervals - 1] - speed[:, fine])
    assert np.median(err) < 0.02 * scale
    assert np.percentile(err, 90) < 0.1 * scale


def test_capacity_holds_the_start_load_through_the_amplifier_lag(rub_setup, rig):
    """A rub state whose AMB load exceeds the capacity (the 24 g start: 1.35 x)
    cannot be unloaded faster than the amplifier lag lets the current follow:
    the capacity rows allow the start's load, axis by axis, at the nodes within
    three lag time constants, and the capacity itself after them. Node 0, the
    given state, is not bounded at all."""
    from relev.model.controller import actuator_rate_rad_s
    from relev.ocp.problem import build_nlp

    su = rub_setup
    case, om = su.case, su.model
    x_init = su.x_init.copy()
    # the rub state with its AMB currents' states doubled: the load beyond the capacity
    y0 = om.output_map @ x_init
    x_init[om.i_cur] *= 2.0
    load = np.abs(np.asarray(om.amb_force(om.output_map @ x_init))).ravel() / rig.amb.capacity_per_axis_n
    base = np.abs(np.asarray(om.amb_force(y0))).ravel() / rig.amb.capacity_per_axis_n
    assert load.max() > 1.05 and base.max() < 1.0
    nlp = build_nlp(case, om, x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    held = case.node_times_s < 3.0 / actuator_rate_rad_s(rig.amb)
    assert 1 < held.sum() < len(held)
    capacity = nlp.row_group == "AMB capacity"
    # the given state: its load is what it is, not a bound to meet
    assert not np.any(capacity & (nlp.row_node == 0))
    for k in range(1, len(held)):
        cap = np.flatnonzero(capacity & (nlp.row_node == k))[0]
        want = np.maximum(1.0, load) if held[k] else np.ones(4)
        assert nlp.ubg[cap : cap + 4] == pytest.approx(want), k
        assert nlp.lbg[cap : cap + 4] == pytest.approx(-want), k


def test_orbit_hold_bounds_the_final_revolution_on_the_models_own_orbit(rub_setup, rig, rotor, sim_model):
    """With ``orbit_hold_revolutions = 1`` the orbit targets at the final
    revolution's nodes are one orbit of the OCP model itself: the reduced
    model run without inputs from the first target passes the others at the
    TDBs and AMBs within the model's error and the snapshots' rounding, and
    its last is the final-node target of the case without the hold. The NLP
    bounds the outputs at those nodes to the targets plus or minus the hold's
    tolerance, and no node before them; the first homotopy's NLP has none of
    those bounds and the same terminal rows."""
    import dataclasses

    from relev.model.simulation.runner import SimOptions
    from relev.ocp.forward import run_model
    from relev.ocp.problem import ORBIT_OUTPUTS, build_nlp
    from relev.ocp.setup import plan_from

    case = dataclasses.replace(rub_setup.case, orbit_hold_revolutions=1)
    su = plan_from(case, rig, rotor, sim_model, rub_setup.rub_run)
    nodes = case.orbit_nodes
    assert len(nodes) == case.intervals_per_revolution + 1 and nodes[-1] == case.n_intervals
    assert su.x_orbit.shape == (su.model.n_x, len(nodes))
    # the same run, cut at the snapshots: equal to the simulator's Newton tolerance
    assert np.abs(su.x_orbit_final - rub_setup.x_orbit_final).max() < 1e-8 * np.abs(rub_setup.x_orbit_final).max()
    om = su.model
    pick = ORBIT_OUTPUTS
    t = case.node_times_s[nodes] - case.node_times_s[nodes[0]]
    run = run_model(om, su.x_orbit[:, 0], t)
    assert run.converged.all() and run.lam_n.max() == 0.0
    y_model, y_target = (om.output_map @ run.x)[pick], (om.output_map @ su.x_orbit)[pick]
    assert np.abs(y_target).max() > 100e-6
    # the budget: the reduced model's own 1 um (test above) and the snapshots'
    # rounding to the simulator's step, half a step along an orbit of speed w r
    rounding = 0.5 * SimOptions().step_s * case.speed_rad_s * np.abs(y_target).max()
    assert np.abs(y_model - y_target).max() < 1e-6 + rounding
    nlp = build_nlp(case, om, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    s_y, tol = nlp.scales["y"][pick], case.orbit_hold_tolerance_m
    for k, y_k in zip(nodes, y_target.T):
        iy = nlp.layout.control(k, "y")[pick]
        assert nlp.lbx[iy] * s_y == pytest.approx(y_k - tol, abs=1e-12), k
        assert nlp.ubx[iy] * s_y == pytest.approx(y_k + tol, abs=1e-12), k
    assert np.all(np.isinf(nlp.ubx[nlp.layout.control(nodes[0] - 1, "y")]))
    assert len(nlp.orbit_hold) == len(pick) * len(nodes)
    free = nlp.without_orbit_hold()
    assert np.all(np.isinf(free.ubx[nlp.orbit_hold])) and np.all(np.isinf(free.lbx[nlp.orbit_hold]))
    others = np.setdiff1d(np.arange(len(nlp.lbx)), nlp.orbit_hold)
    assert np.array_equal(free.lbx[others], nlp.lbx[others]) and np.array_equal(free.ubx[others], nlp.ubx[others])
    terminal = nlp.row_group == "terminal orbit"
    assert np.count_nonzero(terminal) == len(pick)
    assert np.array_equal(free.lbg, nlp.lbg) and np.array_equal(free.ubg, nlp.ubg)


def test_homotopy_sigmas_run_from_start_to_end():
    """nosnoc's schedule by default; a homotopy that starts where it ends (the
    hold's one-stage step) is one stage, not two."""
    from relev.ocp.solver import SolverOptions

    assert SolverOptions().sigmas() == pytest.approx([10.0**-k for k in range(9)])
    assert SolverOptions(sigma_start=1e-2).sigmas() == pytest.approx([10.0**-k for k in range(2, 9)])
    assert SolverOptions(sigma_start=1e-2, sigma_end=1e-2).sigmas() == [1e-2]


def test_warm_ipopt_gets_the_barrier_rule_it_is_labelled_with(monkeypatch):
    """The options that reach IPOPT: a cold stage adaptive from IPOPT's own
    start, a warm one adaptive from 1e-4, and a warm one marked monotone
    with a monotone barrier from 1e-6."""
    import relev.ocp.solver as so

    seen = []
    monkeypatch.setattr(so.ca, "nlpsol", lambda name, plugin, nlp, o: seen.append((plugin, o)))

    class Nlp:
        nlp = None

    opts = so.SolverOptions(progress=False)
    for warm, monotone in ((False, False), (True, False), (True, True)):
        so._make_solver(Nlp(), opts, "ipopt", warm, monotone)
    rules = [(o["ipopt.mu_strategy"], o.get("ipopt.mu_init")) for _, o in seen]
    assert rules == [("adaptive", None), ("adaptive", so.WARM_ADAPTIVE_MU_INIT), ("monotone", so.WARM_MU_INIT)]
    assert so.WARM_MU_INIT < so.WARM_ADAPTIVE_MU_INIT
    assert [so._monotone(opts, s, True) for s in (1e-2, 1e-4, 1e-5)] == [True, True, False]
    assert not so._monotone(opts, 1e-2, False)


def test_orbit_hold_is_a_second_homotopy_from_the_first_solution(monkeypatch):
    """The homotopy without the hold ends at ``hold_sigma_start``; the hold's
    starts from its solution, with IPOPT at that sigma, and runs to
    ``sigma_end``; its stages follow the first ones, flagged. With
    integral-current rows as well, one stage with the hold alone comes in
    between, and each homotopy starts where the one before ended. A
    homotopy that fails is returned with the stages before it (so never
    exported), without the ones after."""
    import relev.ocp.solver as so

    calls = []

    def fake(nlp, z0, opts, held=False):
        calls.append((nlp.name, float(z0[0]), opts.solver, opts.sigma_start, opts.sigma_end, held))
        ok = nlp.name not in failing
        status = "Solve_Succeeded" if ok else "Infeasible_Problem_Detected"
        stage = so.Stage(opts.sigma_start, status, ok, 10, 1.0, 0.0, 0.0, 0.0, opts.solver, held)
        return so.OcpSolution([stage], z0 + 1.0, np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), 1.0, 2.0, 3, 4)

    class Nlp:
        def __init__(self, name: str, hold: int, integral: int) -> None:
            self.name = name
            self.orbit_hold = np.arange(hold)
            self.integral_rows = np.arange(integral)
            self.holds = bool(hold or integral)

        def without_orbit_hold(self) -> Nlp:
            return Nlp("free", 0, 0)

        def without_integral_current(self) -> Nlp:
            return Nlp("hold only", len(self.orbit_hold), 0)

    monkeypatch.setattr(so, "_homotopy", fake)
    opts = so.SolverOptions(progress=False, solver="hybrid")
    hs, end = opts.hold_sigma_start, opts.sigma_end
    failing: set[str] = set()
    sol = so.solve(Nlp("held", 3, 0), np.zeros(2), opts)
    assert calls == [("free", 0.0, "hybrid", 1.0, hs, False), ("held", 1.0, "ipopt", hs, end, True)]
    assert [s.orbit_hold for s in sol.stages] == [False, True] and sol.solve_time_s == 4.0
    calls.clear()
    sol = so.solve(Nlp("all", 3, 4), np.zeros(2), opts)
    assert calls == [
        ("free", 0.0, "hybrid", 1.0, hs, False),
        ("hold only", 1.0, "ipopt", hs, hs, True),
        ("all", 2.0, "ipopt", hs, end, True),
    ]
    assert len(sol.stages) == 3 and sol.solve_time_s == 6.0 and sol.success
    for name in ("free", "hold only"):
        failing.clear()
        failing.add(name)
        calls.clear()
        sol = so.solve(Nlp("all", 3, 4), np.zeros(2), opts)
        assert [c[0] for c in calls] == ["free", "hold only"][: len(calls)] and not sol.success
        assert len(sol.stages) == len(calls)
    assert len(calls) == 2
    # warm-started (from a solved trajectory): one homotopy with the hold, IPOPT from hold_sigma_start
    calls.clear()
    failing.clear()
    so.solve(Nlp("all", 3, 4), np.zeros(2), opts, warm_start=True)
    assert calls == [("all", 0.0, "ipopt", hs, end, True)]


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


def test_integral_current_rows_bound_the_last_node_in_the_hold_homotopy(rub_setup):
    """With ``terminal_integral_current_tolerance_a`` the last node gets one
    row per AMB axis: the integral current the state carries (the rows at the
    initial guess equal the model's map of the guess's last state), bounded
    to the orbit's plus or minus the tolerance. The first homotopy's NLP is
    the NLP without the key: the same rows, bounds and values, and no second
    homotopy. The hold's step drops the rows alone."""
    import dataclasses

    from relev.ocp.problem import build_nlp
    from relev.ocp.recover import initial_guess

    su = dataclasses.replace(rub_setup, case=dataclasses.replace(rub_setup.case, terminal_integral_current_tolerance_a=0.05))
    om = su.model
    plain = build_nlp(rub_setup.case, om, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    assert plain.integral_rows.size == 0 and not plain.holds
    nlp = build_nlp(su.case, om, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    rows = nlp.integral_rows
    assert nlp.holds and len(rows) == 4 and set(nlp.row_group[rows]) == {"terminal integral current"}
    assert len(nlp.lbg) == len(plain.lbg) + 4 and nlp.structure["ng"][-1] == plain.structure["ng"][-1] + 4
    z0 = initial_guess(nlp, su)
    g = np.asarray(nlp.constraint_fn(z0)).ravel()
    x_last = nlp.unscale(z0)[0][:, -1]
    assert g[rows] == pytest.approx(om.integral_current @ x_last, rel=1e-9, abs=1e-12)
    target = om.integral_current @ su.x_orbit_final
    assert np.abs(target).max() > 0.1  # the integrals carry the rotor's weight
    assert nlp.lbg[rows] == pytest.approx(target - 0.05) and nlp.ubg[rows] == pytest.approx(target + 0.05)
    free = nlp.without_orbit_hold()
    assert not free.holds and free.structure == plain.structure and free.nlp["g"].numel() == len(plain.lbg)
    assert np.array_equal(free.lbg, plain.lbg) and np.array_equal(free.ubg, plain.ubg)
    assert np.array_equal(free.row_group, plain.row_group) and np.array_equal(free.lbx, plain.lbx)
    assert np.array_equal(np.asarray(free.constraint_fn(z0)), np.asarray(plain.constraint_fn(z0)))
    # the hold's step drops the rows alone and keeps whatever hold the NLP has
    hold_only = nlp.without_integral_current()
    assert hold_only.integral_rows.size == 0 and np.array_equal(hold_only.orbit_hold, nlp.orbit_hold)
    assert np.array_equal(hold_only.lbg, free.lbg) and hold_only.structure == free.structure
    assert np.array_equal(hold_only.lbx, nlp.lbx) and np.array_equal(hold_only.ubx, nlp.ubx)


def test_violations_name_the_constraint_and_the_node(rub_setup):
    """A current command pushed off its value at one node breaks that node's
    nonlinear-input equation and the next node's carried copy of it, and
    nothing else: the report names those two groups at those nodes' times."""
    from relev.ocp.problem import build_nlp
    from relev.ocp.recover import initial_guess

    su = rub_setup
    nlp = build_nlp(su.case, su.model, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    z0 = initial_guess(nlp, su)
    before = dict((g, v) for g, v, _ in nlp.violations(z0, 1.0))
    k = 40
    z = z0.copy()
    z[nlp.layout.control(k, "u")[1]] += 50.0  # A, far beyond any current
    after = {g: (v, t) for g, v, t in nlp.violations(z, 1.0)}
    times = su.case.node_times_s
    assert after["shooting defects"] == pytest.approx((50.0, times[k + 1]))
    assert after["nonlinear inputs"][1] == pytest.approx(times[k])
    assert after["nonlinear inputs"][0] > 10 * before.get("nonlinear inputs", 0.0)
    hit = ("shooting defects", "nonlinear inputs")
    others = {g: v for g, (v, _) in after.items() if g not in hit}
    assert others == pytest.approx({g: v for g, v in before.items() if g not in hit})


@pytest.fixture(scope="module")
def small(rig, rotor, sim_model):
    """The 22 g case itself: shorter horizons or coarser grids than its 6 x 12
    intervals stalled in the homotopy, so CI solves the real case (about
    9 min, 156 intervals with the contact window)."""
    case = load_case(CASE_DIR / "m22g.toml", rig)
    return solve_case(case, rig, rotor, sim_model, progress=False)


def test_small_ocp_solves_with_complementarity_and_bounds(small, rig):
    sol = small.solution
    assert sol.success, sol.summary()
    assert sol.complementarity_residual_N <= 1.0 and sol.complementarity_residual_m <= 10e-9
    c = small.case
    u = sol.u
    assert np.abs(u[:4]).max() <= c.max_current_a * (1 + 1e-6)
    radial = np.hypot(u[4::2], u[5::2])
    assert radial.max() <= c.max_demand_m * (1 + 1e-6)
    assert np.all(u[:, 0] == 0.0)
    assert np.abs(u[:, -c.intervals_per_revolution :]).max() < 1e-9
    assert np.all(sol.lam_n >= -1e-9)
    # contact only inside the window
    assert np.all(sol.lam_n[:, c.fine_intervals :] == 0.0)


def test_warm_stages_keep_the_barrier_monotone_down_to_its_sigma(small):
    """After the first stage (FATROP, its own rule) each IPOPT stage starts
    from the one before; it keeps the barrier parameter monotone while sigma
    is at least ``monotone_down_to_sigma`` and lets IPOPT adapt it below."""
    from relev.ocp.solver import SolverOptions

    stages = small.solution.stages
    edge = SolverOptions().monotone_down_to_sigma
    # the first stage is FATROP's or, where FATROP stopped, IPOPT's from the guess (adaptive)
    assert (stages[0].solver, stages[0].barrier) in (("fatrop", ""), ("ipopt", "adaptive"))
    assert all(s.solver == "ipopt" for s in stages[1:])
    expected = ["monotone" if s.sigma >= edge * (1 - 1e-9) else "adaptive" for s in stages[1:]]
    assert [s.barrier for s in stages[1:]] == expected
    assert "monotone" in expected and "adaptive" in expected


def test_prediction_is_converged_in_the_step(small):
    """The optimal controls run through the OCP model on a uniform grid four
    times finer than the contact window's: the same forces, and no contact
    (nor the rotor nearer a TDB than the margin, to 2 um) after the window,
    between the nodes as at them."""
    from relev.ocp.forward import run_model

    sol, om, c = small.solution, small.setup.model, small.case
    t = np.linspace(0.0, c.horizon_s, c.horizon_revolutions * 4 * c.contact_intervals_per_revolution + 1)
    run = run_model(om, small.setup.x_init, t, lambda tk: np.array([np.interp(tk, sol.times_s, r) for r in sol.u]))
    assert run.converged.all()
    assert run.lam_n.max() == pytest.approx(sol.predicted_peak_contact_force_N, rel=0.05)
    after = t > c.contact_revolutions * c.revolution_s
    assert run.lam_n[:, after].max() == 0.0
    rel = om.tdb_rotor @ run.x - om.tdb_mass @ run.x
    radius = np.hypot(rel[0::2], rel[1::2])
    assert radius[:, after].max() < om.rig.tdb.clearance_m - c.free_clearance_margin_m + 2e-6


def test_replay_agrees_with_the_prediction(small, replayed):
    """The issue's goal, on the 22 g case: the high-fidelity replay's peak
    contact force within 25 % of the predicted one, and the contact ending
    within one revolution of the predicted time."""
    import dataclasses

    _, _, run = replayed
    rep = dataclasses.replace(small, replay=run).summary()["replay"]
    assert rep["contact_free_at_end"] and rep["stays_contact_free_after_inputs"]
    assert abs(rep["peak_vs_predicted"] - 1.0) <= 0.25, rep
    assert rep["contact_end_difference_revolutions"] <= 1.0, rep


def test_exported_trajectory_carries_the_solution(small, rig, tmp_path):
    tr = trajectory_of(small)
    tr.write(tmp_path / "opt", rig)
    from relev.model.trajectory import InputTrajectory

    back = InputTrajectory.read(tmp_path / "opt.npz", rig)
    assert back.metadata["solver_status"] == small.solution.status
    assert back.metadata["time_origin_s"] == pytest.approx(small.t0)
    assert np.allclose(back.tdb_demand_m, small.solution.u[4:].T)
    assert "predicted_tdb_A_contact_force_N" in back.extra


def test_recovery_figure_is_written_with_a_long_description(small, tmp_path):
    import dataclasses

    case = dataclasses.replace(small.case, description="a very long description " * 20)
    rec = Recovery(case, small.setup, small.nlp, small.solution)
    paths = rec.plot(tmp_path / "recovery", pdf=True)
    assert [p.suffix for p in paths] == [".png", ".pdf"] and all(p.stat().st_size > 0 for p in paths)


def test_unconverged_solve_is_never_exported(small):
    import dataclasses

    from relev.ocp.solver import Stage

    bad = dataclasses.replace(small.solution, stages=[Stage(1.0, "Maximum_Iterations_Exceeded", False, 300, 1.0, 0.0, 5.0, 1e-6)])
    rec = Recovery(small.case, small.setup, small.nlp, bad)
    with pytest.raises(NotConverged, match="did not converge"):
        trajectory_of(rec)


BAD = [
    ("unknown key", 'inputs = "both"', 'inputs = "both"\nintputs = 3', "ocp.intputs: unknown key"),
    ("bad input set", 'inputs = "both"', 'inputs = "all"', "ocp.inputs: must be one of"),
    ("current above bias", "max_current_a = 2.0", "max_current_a = 9.0", "ocp.max_current_a: exceeds the bias current"),
    (
        "bad disk",
        'disks = ["disk1", "disk2", "disk3"]',
        'disks = ["disk7", "disk2", "disk3"]',
        "unbalance.disks: no disk 'disk7'",
    ),
    ("negative mass", "mass_kg = 22.0e-3", "mass_kg = -22.0e-3", "unbalance.mass_kg: must be positive"),
    ("phases short", "phases_deg = [10.0, 0.0, -10.0]", "phases_deg = [10.0, 0.0]", "unbalance.phases_deg: expected 3 numbers"),
    ("window too long", "contact_revolutions = 1", "contact_revolutions = 6", "ocp.contact_revolutions: must leave the final"),
    (
        "orbit hold into the window",
        "contact_revolutions = 1",
        "contact_revolutions = 1\norbit_hold_revolutions = 6",
        "ocp.orbit_hold_revolutions: must leave",
    ),
    ("disturbance at no station", 'station = "disk2"', 'station = "disk9"', "disturbance.station: no station 'disk9'"),
    ("an old-style key", "settle_s = 0.7", "settle_s = 0.7\nhandover_follow_s = 0.3", "rub.handover_follow_s: unknown key"),
    (
        "integral tolerance not positive",
        "contact_revolutions = 1",
        "contact_revolutions = 1\nterminal_integral_current_tolerance_a = 0.0",
        "ocp.terminal_integral_current_tolerance_a: must be positive",
    ),
]


@pytest.mark.parametrize("label,old,new,fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_case_file_is_refused(refused, rig, label, old, new, fragment):
    refused(CASE_DIR / "m22g.toml", old, new, lambda p: load_case(p, rig), fragment)


def test_every_shipped_case_loads_and_the_results_run_names_them(rig):
    """Each case file under ``ocp/cases`` passes the loader's checks under its
    own name, and ``relev results`` asks only for cases that exist (each run
    with the inputs its file gives)."""
    from relev.sim_commands import RESULT_CASES, RESULT_GUESSED_CASES, SCHEDULE_CASES

    cases = {name: load_case(name, rig) for name in available_cases()}
    assert all(c.name == name for name, c in cases.items())
    assert set(RESULT_CASES) | set(RESULT_GUESSED_CASES) | set(SCHEDULE_CASES) <= set(cases)
    # each guess is written by the schedules part, which runs first
    assert all(rel.split("/")[:2] in (["schedules", n] for n in SCHEDULE_CASES) for rel in RESULT_GUESSED_CASES.values())
    assert [cases[n].inputs for n in RESULT_CASES] == ["both", "both", "tdb", "tdb", "both"]
    assert cases["m24g_tdb"].inputs == "tdb"


def test_cli_refuses_a_bad_case_with_exit_2(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text((CASE_DIR / "m22g.toml").read_text().replace("horizon_revolutions = 6", "horizon_revolutions = 1"))
    r = subprocess.run(
        [sys.executable, "-m", "relev.cli", "recover", "--case", str(p), "--out", str(tmp_path)], capture_output=True, text=True
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "ocp.horizon_revolutions" in r.stderr


@pytest.fixture(scope="module")
def replayed(small, rig, sim_model, tmp_path_factory):
    """The exported trajectory read back from its file and replayed."""
    from relev.model.trajectory import InputTrajectory
    from relev.ocp.recover import replay

    path = trajectory_of(small).write(tmp_path_factory.mktemp("traj") / "opt", rig, formats=("npz",))[0]
    tr = InputTrajectory.read(path, rig)
    return path, tr, replay(small, sim_model, tr)


def test_replay_on_the_ocp_rotor_starts_from_the_projected_rub(small, replayed):
    """The OCP-rotor replay starts from the rub state projected onto the
    reduced basis: at the first record (0.1 ms in) the rotor at each TDB is
    within 1 um of the FE replay's and the TDB ring within 10 nm (the
    committed 22 g plan: 73 nm and 2.4 nm). On the 22 g plan, a rub released
    without impacts, its peak is within 10 % of the FE replay's (committed:
    1,066 against 1,034 N); the summary reports it with the rotor's size."""
    from relev.ocp.recover import replay_on_ocp_rotor

    _, tr, full = replayed
    own = replay_on_ocp_rotor(small, tr)
    red = small.setup.model.reduced
    st = small.setup.rub_state
    assert own.final_state.q.shape[0] == red.n_dof + 4
    for name in small.setup.model.tdb_names:
        a = full.channels[f"tdb_{name}_rotor_radius_m"][0]
        b = own.channels[f"tdb_{name}_rotor_radius_m"][0]
        assert abs(a - b) < 1e-6, name
    rubbing = [name for name, lam in zip(small.setup.model.tdb_names, st.lam) if lam > 0]
    assert rubbing  # the projected state is a rub
    for name in rubbing:
        ch = f"tdb_{name}_bearing_x_m"
        assert abs(own.channels[ch][0] - full.channels[ch][0]) < 1e-8, name
    assert own.peak_contact_force_N == pytest.approx(full.peak_contact_force_N, rel=0.1)
    rec = Recovery(small.case, small.setup, small.nlp, small.solution, replay_ocp_rotor=own)
    s = rec.summary()["replay_ocp_rotor"]
    assert s["rotor_dof"] == red.n_dof and s["peak_contact_force_N"] == own.peak_contact_force_N


def test_replay_applies_the_files_inputs(replayed, rig):
    from relev.model.trajectory import amb_axes

    _, tr, run = replayed
    t = run.time_s - tr.metadata["time_origin_s"]
    inside = (t >= 0) & (t <= tr.times_s[-1])
    for k, ax in enumerate(amb_axes(rig)):
        want = np.interp(t[inside], tr.times_s, tr.amb_current_a[:, k])
        assert np.allclose(run.channels[f"amb_{ax}_input_A"][inside], want, atol=1e-9)
    for j, name in enumerate(("A", "B")):
        radial = np.hypot(*(np.interp(t[inside], tr.times_s, tr.tdb_demand_m[:, 2 * j + c]) for c in (0, 1)))
        demand = np.hypot(run.channels[f"tdb_{name}_piston_demand_x_m"], run.channels[f"tdb_{name}_piston_demand_y_m"])
        assert np.allclose(demand[inside], radial, atol=1e-12)
    assert np.abs(run.channels["amb_A+45_input_A"][t > tr.times_s[-1] + 1e-4]).max() == 0.0


def test_robustness_identity_sample_reproduces_the_replay(small, rig, replayed):
    """A sample with no perturbation is the replay of the exported trajectory."""
    from relev.ocp.robustness import Job, Perturbation, Robustness, run_sample, wilson_interval

    path, _, nominal = replayed
    identity = Perturbation(0, (1.0,) * 3, (0.0,) * 3, 0.0, rig.tdb.friction_coefficient)
    row = run_sample(identity, Job(str(CASE_DIR / "m22g.toml"), None, str(path), 1e-5))
    assert row["rub"] and row["rub_tdb"] == small.setup.first_tdb
    assert row["optimal_success"] == nominal.contact_free_at_end
    assert row["optimal_peak_N"] == pytest.approx(nominal.peak_contact_force_N, rel=1e-6)
    # with no start shift the keyphasor trigger fires at once: the same run
    assert row["optimal_keyphasor_success"] == row["optimal_success"]
    assert row["optimal_keyphasor_peak_N"] == pytest.approx(row["optimal_peak_N"], rel=1e-12)
    assert "optimal_replanned_success" not in row
    assert Perturbation.draw(5, 3, 3, 0.005) == Perturbation.draw(5, 3, 3, 0.005) != Perturbation.draw(5, 4, 3, 0.005)
    rates = Robustness("m22g", 0, [row]).rates()
    assert rates["optimal"]["samples_in_rub"] == 1
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and 0.2 < hi < 0.35


def test_plan_from_the_rub_run_is_the_prepared_setup(small, rig, rotor, sim_model):
    """Re-planning starts from a measured state through the same code path
    the main job takes: from the main job's own rub run it gives its setup."""
    from relev.ocp.setup import plan_from

    su = small.setup
    again = plan_from(small.case, rig, rotor, sim_model, su.rub_run)
    assert again.t0_s == su.t0_s
    for name in ("x_init", "x_guess", "lam_guess_n", "u_guess", "x_orbit_final"):
        assert np.array_equal(getattr(again, name), getattr(su, name)), name


def test_an_unconverged_replan_counts_as_a_failure_and_is_not_played(replayed, rig, monkeypatch):
    import dataclasses

    import relev.ocp.robustness as rb

    path, _, _ = replayed
    capped = rb.replan_options
    monkeypatch.setattr(rb, "replan_options", lambda case: [dataclasses.replace(o, max_iter=1) for o in capped(case)])
    shifted = rb.Perturbation(0, (1.0,) * 3, (0.0,) * 3, 1e-3, rig.tdb.friction_coefficient)
    row = rb.run_sample(shifted, rb.Job(str(CASE_DIR / "m22g.toml"), None, str(path), 1e-5, replan_samples=1))
    assert row["rub"] and row["replan_converged"] is False and len(row["replan_iterations"]) == 2
    assert row["optimal_replanned_success"] is False and row["optimal_replanned_peak_N"] is None
    res = rb.Robustness("m22g", 0, [row, {**row, "index": 1}, {k: v for k, v in row.items() if "replan" not in k}])
    assert res.strategies[:3] == ["optimal", "optimal_keyphasor", "optimal_replanned"]
    rates = res.rates()
    assert rates["optimal"]["samples_in_rub"] == 3 and rates["optimal_replanned"]["samples_in_rub"] == 2
    assert res.replan_summary()["paired_rates"]["optimal"]["samples_in_rub"] == 2


def test_robustness_resumes_from_its_checkpoint_without_recomputing(tmp_path):
    """The mapper stands in for the simulations: this checks the bookkeeping."""
    import dataclasses
    import json

    from relev.ocp.robustness import Job, robustness

    traj = tmp_path / "inputs.npz"
    traj.write_bytes(b"first")
    job = Job(str(CASE_DIR / "m22g.toml"), None, str(traj), 1e-5)
    seen: list[int] = []

    def mapper(fn, items, job_, stop=None):
        for k, p in enumerate(items):
            if len(seen) == stop:
                raise KeyboardInterrupt
            seen.append(p.index)
            row = {**dataclasses.asdict(p), "rub": True, "message": "", "optimal_success": False}
            if p.index < job_.replan_samples:
                row["replan_converged"] = False
            yield k, row

    ck = tmp_path / "ck.json"
    with pytest.raises(KeyboardInterrupt):
        robustness(job, 6, 0, lambda fn, items, j: mapper(fn, items, j, stop=4), progress=False, checkpoint=ck)
    resumed = robustness(job, 6, 0, mapper, progress=False, checkpoint=ck)
    assert seen == [0, 1, 2, 3, 4, 5]
    whole = robustness(job, 6, 0, mapper, progress=False)
    assert json.loads(json.dumps(resumed.rows)) == json.loads(json.dumps(whole.rows))
    seen.clear()
    robustness(job, 6, 1, mapper, progress=False, checkpoint=ck)  # another seed: nothing reused
    assert seen == list(range(6))
    # more re-planned samples: only those that lack the arm are run again; fewer: none
    seen.clear()
    more = robustness(dataclasses.replace(job, replan_samples=2), 6, 1, mapper, progress=False, checkpoint=ck)
    assert seen == [0, 1] and sum("replan_converged" in r for r in more.rows) == 2
    seen.clear()
    fewer = robustness(dataclasses.replace(job, replan_samples=1), 6, 1, mapper, progress=False, checkpoint=ck)
    assert seen == [] and [r["index"] for r in fewer.rows if "replan_converged" in r] == [0]
    traj.write_bytes(b"solved again")  # same file name, other trajectory: nothing reused
    robustness(job, 6, 1, mapper, progress=False, checkpoint=ck)
    assert seen == list(range(6))
