"""The recovery NLP: the guess, its rows and bounds, the orbit hold, the integral rows, where a solve stands."""

from __future__ import annotations

import numpy as np
import pytest


def test_initial_guess_is_consistent_between_the_nodes(rub_setup):
    """At the initial guess, the NLP's clearance checks between the nodes (a
    carried state plus the next node's inputs) equal the rotor's squared
    distance from each TDB centre at those instants, propagated from the node
    by the dense first-order hold, and the carried states have no defect."""
    import casadi as ca

    from relev.ocp.dynamics import first_order_hold
    from relev.ocp.nlp import DISP_SCALE_M
    from relev.ocp.problem import build_nlp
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


def test_a_case_without_a_contact_window_builds(rub_setup, rig, rotor, sim_model):
    """``contact_revolutions = 0`` (the documented default): every interval
    on the coarse grid, no clearance checks between the nodes, and the
    stage-wise structure adds up."""
    import dataclasses

    from relev.ocp.problem import build_nlp
    from relev.ocp.start import prepare

    case = dataclasses.replace(rub_setup.case, contact_revolutions=0)
    su = prepare(case, rig, rotor, sim_model)
    nlp = build_nlp(case, su.model, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    assert nlp.structure["N"] == case.horizon_revolutions * case.intervals_per_revolution
    assert "TDB clearance between the nodes" not in set(nlp.row_group)
    assert not nlp.layout.sub_nodes.any() and nlp.layout.n_sub == 0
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
    """A rub state whose AMB load exceeds the capacity (the 22 g start's
    currents doubled: 2.1 x; the start itself is at 1.11 x)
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
    assert load.max() > 1.05 * max(base.max(), 1.0)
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
    from relev.ocp.start import plan_from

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
