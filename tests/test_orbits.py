"""Periodic orbits by harmonic balance: against the linear loop, the simulator, and themselves."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from relev.analysis.coexistence import linear_tdb_orbit
from relev.analysis.orbit_map import SEED_BLOW, SEED_CHECKPOINTS, SEED_REVOLUTIONS
from relev.analysis.orbit_sensitivity import default_variants
from relev.model.orbits.balance import OrbitProblem
from relev.model.orbits.continuation import continue_orbits
from relev.model.orbits.curves import fold_curve
from relev.model.orbits.floquet import floquet
from relev.model.orbits.seed import SEED_OPTIONS, START_CLEARANCE_FRACTION, clear_start, simulated_orbit
from relev.model.orbits.turning import CORNER_NOTE, Penetration, at_penetration, fold_by_penetration, grazing, rub_fold
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.assembly import build_sim_model, load_models
from relev.model.simulation.inputs import SimSetup, SpeedProfile
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.simulation.state import initial_state, tdb_offsets_m


@pytest.fixture(scope="module")
def sm():
    return load_models()[2]


@pytest.fixture(scope="module")
def rub22(sm):
    """The synchronous rub at 22 g / 1170 rad/s, fitted from 200 revolutions after the blow on.
    It is unstable (a torus): the simulator rubs quasi-periodically about it, and Newton's method
    converges from the fit at some phases of the modulation and not at others, so the fit is
    tried every 20 revolutions until it does."""
    pb = OrbitProblem(sm, harmonics=5)
    return simulated_orbit(pb, 1170.0, 22e-3, SEED_BLOW, 300, checkpoints=(200, 220, 240, 260, 280))


def test_small_orbit_is_the_linear_loop_response(sm):
    # at 1 g the AMB law is linear to within 1e-3 and nothing touches: the orbit is the linear loop's
    pb = OrbitProblem(sm, harmonics=3)
    o = pb.solve(1000.0, 1e-3)
    rig = sm.rig
    lin = linear_tdb_orbit(rig, sm.rotor, pb.unbalance.scaled(1e-3), 1000.0)
    assert o.converged
    # linear_tdb_orbit is the rotor's absolute radius; the rings sag under gravity only (a mean offset)
    g = o.samples()[pb.channels.gap]
    first = max(float(np.hypot(*o.coef[pb.channels.gap][2 * j, 1:3])) for j in range(2))
    assert abs(first - lin) / lin < 2e-2
    assert np.isfinite(g).all()


def test_jacobian_matches_finite_differences(rub22):
    pb = rub22.problem
    y = pb.scaled(rub22.coef)
    _r, low_rank, _ = pb.residual(y, 1170.0, 22e-3)
    jac = low_rank.dense()
    rng = np.random.default_rng(1)
    for k in rng.choice(len(y), 6, replace=False):
        e = np.zeros_like(y)
        e[k] = 1e-7
        fd = (pb.residual(y + e, 1170.0, 22e-3, False)[0] - pb.residual(y - e, 1170.0, 22e-3, False)[0]) / 2e-7
        assert np.max(np.abs(fd - jac[:, k])) < 1e-4 * max(1.0, np.max(np.abs(jac[:, k])))


def test_low_rank_solves_match_the_dense_jacobian(rub22):
    # Woodbury on the active inputs, plain and bordered (the fold search's system), against dense solves
    pb = rub22.problem
    y = pb.scaled(rub22.coef)
    r, jac, dr_dg = pb.residual(y, 1170.0, 22e-3)
    dense = jac.dense()
    assert 0 < jac.rank < len(y)
    x = jac.solve(r)
    assert np.allclose(x, np.linalg.solve(dense, r), rtol=1e-8, atol=1e-10 * np.max(np.abs(x)))
    grad = Penetration(pb).gradient(y)
    a = np.block([[dense, dr_dg[:, None]], [grad[None, :], np.zeros((1, 1))]])
    rhs = np.append(r, 1.0)
    xb = jac.solve_bordered(dr_dg, grad, 0.0, rhs)
    assert np.allclose(xb, np.linalg.solve(a, rhs), rtol=1e-8, atol=1e-10 * np.max(np.abs(xb)))


def test_seed_tried_at_checkpoints_reaches_the_same_rub(rub22):
    from relev.analysis.orbit_map import SEED_CHECKPOINTS

    early = simulated_orbit(rub22.problem, 1170.0, 22e-3, SEED_BLOW, 200, checkpoints=SEED_CHECKPOINTS)
    assert early.converged and early.in_contact
    assert np.max(np.abs(early.coef - rub22.coef)) < 1e-6 * np.max(np.abs(rub22.coef))


def test_rub_orbit_against_the_simulator(sm, rub22):
    # the synchronous rub at 22 g / 1170 rad/s is unstable (a torus): the simulator rubs quasi-periodically
    # about it, and its mean force and radius over ten revolutions are the orbit's within 5 % and 1 %
    assert rub22.converged and rub22.in_contact
    f_orbit = rub22.contact_force_N().mean(axis=1)[1]
    r_orbit = rub22.tdb_radius_m()[1]
    period = 2 * np.pi / 1170.0
    setup = SimSetup(300 * period, SpeedProfile.constant(1170.0), rub22.problem.unbalance.scaled(22e-3), disturbances=[SEED_BLOW])
    run = simulate(sm, setup, SimOptions(step_s=1e-5, energy_audit="off", progress=False))
    t = run.channels["time_s"]
    keep = t > t[-1] - 10 * period
    f_sim = run.channels["tdb_B_contact_force_N"][keep].mean()
    r_sim = run.channels["tdb_B_relative_radius_m"][keep].max()
    assert abs(f_orbit - f_sim) / f_sim < 0.05
    assert abs(r_orbit - r_sim) / r_sim < 0.01
    st = floquet(rub22, 128)
    assert not st["stable"] and st["kind"] == "torus"
    means = [
        run.channels["tdb_B_contact_force_N"][(t > t[-1] - (k + 1) * period) & (t <= t[-1] - k * period)].mean()
        for k in range(10)
    ]
    assert np.ptp(means) / np.mean(means) > 0.1


def test_stable_rub_below_the_critical_is_where_a_decelerated_run_settles(sm):
    """Floquet and the simulator agree on a stable rub: 760 rad/s, 22.5 g, reached from 1150 rad/s."""
    from relev.analysis.orbit_map import orbit_map
    from relev.analysis.orbit_validation import validate_point

    m = orbit_map(sm, [760.0, 1150.0], [22.5e-3], stability=True, progress=False)
    o = m.speeds[0].rub_orbits[22.5e-3]
    assert o.stability["stable"]
    row = validate_point(o.problem, 760.0, 22.5e-3, "rub", 400, orbit=o, approach_rad_s=1150.0)
    assert row["simulation_periodic"] and row["stability_agrees"]
    assert row["force_error"] < 1e-3 and row["radius_error"] < 1e-4


def test_floquet_converges_in_samples_and_basis(rub22):
    a = floquet(rub22, 256)["max_multiplier"]
    b = floquet(rub22, 512)["max_multiplier"]
    c = floquet(rub22, 256, cutoff_rad_s=5e5)["max_multiplier"]
    assert abs(a - b) < 0.005 and abs(a - c) < 2e-3


def test_free_orbit_is_stable(sm):
    st = floquet(OrbitProblem(sm, harmonics=3).solve(1000.0, 12e-3), 64)
    assert st["stable"]


def test_rub_fold_converges_in_harmonics(rub22, sm):
    folds = []
    for h in (5, 8):
        pb = OrbitProblem(sm, harmonics=h)
        start = pb.solve(1170.0, 22e-3, rub22)
        br = continue_orbits(pb, "mass", 1170.0, 22e-3, 5e-3, start=start, direction=-1.0)
        folds.append(br.folds[0]["mass_kg"])
    assert abs(folds[0] - folds[1]) / folds[1] < 5e-3
    # the fold is a minimum of the mass along the branch: every orbit before it is heavier
    assert 15e-3 < folds[1] < 20e-3


def test_direct_fold_matches_continuation(rub22):
    pb = rub22.problem
    br = continue_orbits(pb, "mass", 1170.0, 22e-3, 5e-3, start=rub22, direction=-1.0)
    tp = fold_by_penetration(pb, rub22)
    assert tp.converged and tp.orbit.in_contact
    assert abs(tp.mass_kg - br.folds[0]["mass_kg"]) < 0.02e-3
    # a branch asked for its first fold ends there, with the same fold
    first = continue_orbits(pb, "mass", 1170.0, 22e-3, 5e-3, start=rub22, direction=-1.0, max_folds=1)
    assert first.stopped == "folds" and first.folds == br.folds[:1] and len(first.orbits) <= len(br.orbits)
    # below the fold Newton's method finds no rub near the fold orbit
    below = pb.solve(1170.0, tp.mass_kg - 0.2e-3, tp.orbit)
    assert not (below.converged and below.in_contact)


def test_fold_carried_in_speed_and_a_corner_fold_is_the_branch_minimum(rub22):
    pb = rub22.problem
    speeds = [1170.0, 1120.0, 1070.0, 1020.0, 970.0, 920.0, 900.0, 887.5, 875.0, 862.5, 850.0]
    folds, heavy = fold_curve(pb, rub22, speeds)
    assert all(folds[w].converged for w in speeds)
    # the minimum rub unbalance falls with speed down to 875 rad/s (it turns near 860)
    masses = [folds[w].mass_kg for w in speeds[:-2]]
    assert all(a > b for a, b in itertools.pairwise(masses))
    # each fold carried in speed agrees with a search started from the rub at 22 g at that speed
    for w in (1070.0, 970.0):
        alone = rub_fold(pb, heavy[w])
        assert alone.converged and abs(alone.mass_kg - folds[w].mass_kg) < 0.02e-3
    corners = [w for w in speeds if folds[w].note == CORNER_NOTE]
    assert corners, "the partial rub near 860 rad/s turns at a corner of the branch"
    pen = Penetration(pb)
    for w in corners:
        tp = folds[w]
        y0 = pb.scaled(tp.orbit.coef)
        q0 = pen(y0)
        for dq in (-1e-3, 1e-3):
            _, g, t = at_penetration(pb, pen, w, q0 * (1 + dq), y0, tp.mass_kg * 1e3)
            assert t is not None and g * 1e-3 >= tp.mass_kg - 1e-9


def test_map_outcome_between_grazing_and_the_fold_is_a_touch():
    from relev.analysis.orbit_map import OrbitMap, SpeedLine

    line = SpeedLine(840.0, grazing_mass_kg=9.9e-3, min_rub_mass_kg=10.7e-3)
    m = OrbitMap(np.array([840.0]), np.array([7.5e-3, 10e-3, 12.5e-3]), [line], 5, (0.0,), {})
    assert [m.outcome(i, 0) for i in range(3)] == ["free", "touch", "rub"]
    wide = SpeedLine(1000.0, grazing_mass_kg=17.2e-3, min_rub_mass_kg=13.8e-3)
    m = OrbitMap(np.array([1000.0]), np.array([10e-3, 15e-3, 20e-3]), [wide], 5, (0.0,), {})
    assert [m.outcome(i, 0) for i in range(3)] == ["free", "coexist", "rub"]


def test_grazing_separates_free_from_touching_orbits(sm):
    pb = OrbitProblem(sm, harmonics=3)
    tp = grazing(pb, 1000.0)
    assert tp.converged
    c = sm.rig.tdb.clearance_m
    lo = pb.solve(1000.0, tp.mass_kg * 0.999, tp.orbit)
    assert lo.converged and not lo.in_contact and lo.tdb_radius_m().max() < c
    # just above it the orbit of the rotor without contact crosses the clearance
    pb.contact_softening = 0.0
    hi = pb.solve(1000.0, tp.mass_kg * 1.001, tp.orbit)
    pb.contact_softening = 1.0
    assert hi.converged and hi.tdb_radius_m().max() > c


def test_bias_with_capacity_kept_leaves_the_fold_unchanged(sm):
    """With the current limit at the bias, scaling the bias and the force coefficient
    so the capacity stays, and re-designing the loop, rescales the currents only."""
    from relev.analysis.orbit_sensitivity import _bias, evaluate_variant

    speeds = (1047.0,)
    base, seed = evaluate_variant(sm.rig, "base", "", "", speeds, 5)
    low, _ = evaluate_variant(_bias(0.8)(sm.rig), "bias", "", "", speeds, 5, seed)
    assert np.isfinite(base.fold_kg[1047.0])
    assert abs(low.fold_kg[1047.0] - base.fold_kg[1047.0]) < 1e-3 * base.fold_kg[1047.0]
    assert low.k_eq_n_m[840.0] == pytest.approx(sm.rig.amb.equivalent_stiffness_n_m, rel=1e-6)


def test_speed_continuation_follows_the_rub(rub22):
    pb = rub22.problem
    br = continue_orbits(pb, "speed", 22e-3, 1170.0, 1120.0, start=rub22, max_step=1.0)
    assert br.stopped == "reached" and all(o.in_contact for o in br.orbits)


def test_a_seed_run_starts_clear_of_the_tdbs(sm):
    c = sm.rig.tdb.clearance_m
    setup = SimSetup(0.01, SpeedProfile.constant(1047.0), OrbitProblem(sm, 3).unbalance.scaled(25e-3))
    linear = initial_state(sm, setup)
    radius = np.hypot(*tdb_offsets_m(sm, sm.ymat @ linear.q).T).max()
    # above grazing the linear orbit sits deep inside the ring
    assert radius > 1.1 * c and linear.lam.max() > 0
    cleared = clear_start(sm, setup)
    # within the static sag, which does not scale with the unbalance
    assert np.hypot(*tdb_offsets_m(sm, sm.ymat @ cleared.q).T).max() == pytest.approx(START_CLEARANCE_FRACTION * c, rel=1e-2)
    assert cleared.lam.max() == 0.0
    light = replace(setup, unbalance=setup.unbalance.scaled(0.1))
    assert np.array_equal(clear_start(sm, light).q, initial_state(sm, light).q)


def test_a_rig_with_inboard_ambs_gets_its_rub_seed_from_the_cleared_start():
    # AMBs 15 mm further inboard: started on its linear orbit, 20 g at 1047 rad/s throws the
    # rotor into the AMB stator at once; from the cleared start it settles into a rub
    rig = load_rig()
    variant = next(v for v in default_variants(rig) if v.label == "AMB-TDB 75 mm").apply(rig)
    vsm = build_sim_model(variant, build_rotor(variant))
    pb = OrbitProblem(vsm, harmonics=5)
    period = 2 * np.pi / 1047.0
    setup = SimSetup(60 * period, SpeedProfile.constant(1047.0), pb.unbalance.scaled(20e-3), disturbances=[SEED_BLOW])
    assert simulate(vsm, setup, SEED_OPTIONS).partial
    o = simulated_orbit(pb, 1047.0, 20e-3, SEED_BLOW, SEED_REVOLUTIONS, checkpoints=SEED_CHECKPOINTS)
    assert o.converged and o.in_contact


def test_cli_orbits_json(tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "relev.cli",
            "orbits",
            "--speeds",
            "1150",
            "1150",
            "25",
            "--masses-g",
            "20",
            "23",
            "--no-stability",
            "--out",
            str(tmp_path),
            "--json",
        ],
        capture_output=True,
        text=True,
        check=True,
    )

    d = json.loads(out.stdout)
    assert 16e-3 < d["min_rub_mass_kg"][0] < 18.5e-3 and d["grazing_mass_kg"][0] > 23e-3
    assert (tmp_path / "orbits.json").exists() and (tmp_path / "orbits.png").exists()
    assert [o["mass_kg"] for o in d["speeds"][0]["rub_orbits"]] == [23e-3, 20e-3]
    # the co-existence region alone: the same fold and grazing, no orbits at the grid's masses
    grid = ["--speeds", "1150", "1150", "25", "--masses-g", "20", "23"]
    region = subprocess.run(
        [sys.executable, "-m", "relev.cli", "orbits", *grid, "--region-only", "--out", str(tmp_path / "region"), "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    r = json.loads(region.stdout)
    assert r["speeds"][0]["rub_orbits"] == []
    assert r["min_rub_mass_kg"] == d["min_rub_mass_kg"] and r["grazing_mass_kg"] == d["grazing_mass_kg"]


def test_cli_sensitivity_bad_parameter(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "relev.cli", "sensitivity", "--only", "nope", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2 and "--only" in out.stderr and "Traceback" not in out.stderr


def test_cli_orbits_bad_speeds(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "relev.cli", "orbits", "--speeds", "1150", "1100", "25", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2 and "--speeds" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize("n_parameters", [1, 3, 6])
def test_sensitivity_figure_for_any_number_of_parameters(tmp_path, n_parameters):
    from relev.analysis.orbit_sensitivity import SensitivityResult, VariantResult

    d = json.loads((Path(__file__).parents[1] / "results" / "orbits" / "sensitivity.json").read_text())

    def result(v):
        return VariantResult(
            v["parameter"],
            v["label"],
            v["why"],
            v["first_flexural_rad_s"],
            [tuple(b) for b in v["figure2_band_rad_s"]],
            *({float(w): x for w, x in v[k].items()} for k in ("k_eq_n_m", "c_eq_n_s_m", "fold_kg", "grazing_kg")),
            v["max_real_part_per_s"],
        )

    params = list(dict.fromkeys(v["parameter"] for v in d["variants"]))[:n_parameters]
    res = SensitivityResult(result(d["base"]), [result(v) for v in d["variants"] if v["parameter"] in params], 1047.0)
    (png,) = res.plot(tmp_path / "sensitivity")
    assert png.stat().st_size > 10_000
