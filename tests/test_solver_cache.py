"""The built-solver cache: a hit gives the same solution bit for bit, a changed case misses."""

from __future__ import annotations

import dataclasses
import os

import casadi as ca
import numpy as np
import pytest

from relev.ocp import solver_cache
from relev.ocp.case import load_case
from relev.ocp.problem import build_nlp
from relev.ocp.recover import initial_guess
from relev.ocp.solver import SolverOptions, solve
from relev.ocp.start import prepare


@pytest.fixture(scope="module")
def small(rig, rotor, sim_model):
    """A short 22 g problem (2 revolutions, a coarse contact window), its setup and its NLP."""
    case = dataclasses.replace(
        load_case("m22g", rig), horizon_revolutions=2, contact_intervals_per_revolution=24, guess_follow_revolutions=1
    )
    su = prepare(case, rig, rotor, sim_model)
    nlp = build_nlp(case, su.model, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    return case, su, nlp


def _opts(directory) -> SolverOptions:
    # IPOPT alone, a few iterations of the first stage, expanded to SX as FATROP is (a solver worth caching)
    return SolverOptions(
        solver="ipopt",
        sigma_start=1.0,
        sigma_end=1.0,
        max_iter=4,
        progress=False,
        ipopt_derivatives="expand",
        cache_dir=directory,
    )


def test_a_hit_gives_the_same_solution_bit_for_bit_without_building(small, tmp_path, monkeypatch):
    _, su, nlp = small
    z0 = initial_guess(nlp, su)
    first = solve(nlp, z0, _opts(tmp_path))
    entries = sorted(tmp_path.glob("*.casadi"))
    assert len(entries) == 1, entries

    def refuse(*args, **kwargs):
        raise AssertionError("a solver was built although the cache holds it")

    monkeypatch.setattr(solver_cache.ca, "nlpsol", refuse)
    again = solve(nlp, z0, _opts(tmp_path))
    assert sorted(tmp_path.glob("*.casadi")) == entries
    assert np.array_equal(first.z, again.z)
    assert [s.iterations for s in first.stages] == [s.iterations for s in again.stages]
    # and a solve without the cache is the same one
    monkeypatch.undo()
    plain = solve(nlp, z0, _opts(None))
    assert np.array_equal(first.z, plain.z)


def test_a_changed_case_misses_and_a_changed_bound_hits(small, tmp_path):
    case, su, nlp = small
    options = {"ipopt.print_level": 0}
    key = solver_cache.solver_key(nlp.nlp, "ipopt", options)
    reweighted = dataclasses.replace(case, weight_force=2 * case.weight_force)
    other = build_nlp(reweighted, su.model, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    assert solver_cache.solver_key(other.nlp, "ipopt", options) != key
    # the current bound enters the solve's bounds, not the NLP's functions
    rebound = dataclasses.replace(case, max_current_a=1.0)
    same = build_nlp(rebound, su.model, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    assert not np.array_equal(same.ubx, nlp.ubx)
    assert solver_cache.solver_key(same.nlp, "ipopt", options) == key
    assert solver_cache.solver_key(nlp.nlp, "ipopt", {"ipopt.print_level": 5}) != key
    assert solver_cache.solver_key(nlp.nlp, "fatrop", options) != key


def test_a_broken_entry_is_rebuilt(tmp_path):
    x = ca.MX.sym("x")
    nlp = {"x": x, "f": (x - 1) ** 2, "g": x}
    opts = {"print_time": 0, "ipopt.print_level": 0, "ipopt.sb": "yes"}
    key = solver_cache.solver_key(nlp, "ipopt", opts)
    (tmp_path / f"ipopt-{key}.casadi").write_text("not a solver")
    solver, hit = solver_cache.cached_nlpsol("s", "ipopt", nlp, opts, tmp_path)
    assert not hit
    assert float(solver(x0=0, lbg=-10, ubg=10)["x"]) == pytest.approx(1.0)
    _, hit = solver_cache.cached_nlpsol("s", "ipopt", nlp, opts, tmp_path)
    assert hit == "disk"
    assert not list(tmp_path.glob(".tmp-*"))


def test_prune_keeps_the_newest_entries_within_the_limit(tmp_path):
    for i in range(4):
        p = tmp_path / f"ipopt-{i}.casadi"
        p.write_bytes(b"x" * 100)
        os.utime(p, (1000 + i, 1000 + i))
    removed = solver_cache.prune(tmp_path, max_bytes=250)
    assert sorted(p.name for p in removed) == ["ipopt-0.casadi", "ipopt-1.casadi"]
    assert solver_cache.prune(tmp_path, max_bytes=10) == [tmp_path / "ipopt-2.casadi"]
    assert [p.name for p in tmp_path.glob("*.casadi")] == ["ipopt-3.casadi"]


def test_the_environment_sets_or_turns_off_the_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("RELEV_CACHE_DIR", str(tmp_path))
    assert solver_cache.default_cache_dir() == tmp_path
    monkeypatch.setenv("RELEV_CACHE_DIR", "off")
    assert solver_cache.default_cache_dir() is None
    assert SolverOptions().cache_dir is None
    monkeypatch.delenv("RELEV_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert solver_cache.default_cache_dir() == tmp_path / "relev" / "solvers"


def test_kept_solvers_are_reused_and_the_oldest_dropped(monkeypatch):
    x = ca.MX.sym("x")
    opts = {"print_time": 0, "ipopt.print_level": 0, "ipopt.sb": "yes"}
    nlps = [{"x": x, "f": (x - k) ** 2, "g": x} for k in range(solver_cache.KEPT_SOLVERS + 1)]
    monkeypatch.setattr(solver_cache, "_KEPT", type(solver_cache._KEPT)())
    first, hit = solver_cache.cached_nlpsol("s", "ipopt", nlps[0], opts, None, keep=True)
    assert not hit
    again, hit = solver_cache.cached_nlpsol("s", "ipopt", nlps[0], opts, None, keep=True)
    assert hit == "kept" and again is first
    # without keep nothing is kept or looked up
    plain, hit = solver_cache.cached_nlpsol("s", "ipopt", nlps[0], opts, None)
    assert not hit and plain is not first
    for nlp in nlps[1:]:
        solver_cache.cached_nlpsol("s", "ipopt", nlp, opts, None, keep=True)
    assert len(solver_cache._KEPT) == solver_cache.KEPT_SOLVERS
    _, hit = solver_cache.cached_nlpsol("s", "ipopt", nlps[0], opts, None, keep=True)
    assert not hit


def test_derivative_options_are_made_only_for_a_build_and_change_the_key(monkeypatch):
    """A solver with its own derivatives (IPOPT's ``grad_f``) makes them when
    it is built, not when a kept one is found; with and without them are two solvers."""
    x = ca.MX.sym("x")
    nlp = {"x": x, "f": (x - 2.0) ** 2, "g": x}
    opts = {"print_time": 0, "ipopt.print_level": 0, "ipopt.sb": "yes"}
    p = ca.MX.sym("p", 0, 1)
    made = []

    def derivatives():
        made.append(1)
        return {"grad_f": ca.Function("grad_f", [x, p], [nlp["f"], 2 * (x - 2.0)], ["x", "p"], ["f", "grad_f_x"])}

    monkeypatch.setattr(solver_cache, "_KEPT", type(solver_cache._KEPT)())
    first, hit = solver_cache.cached_nlpsol("s", "ipopt", nlp, opts, None, keep=True, functions=derivatives)
    assert not hit and made == [1]
    assert float(first(x0=0.0)["x"]) == pytest.approx(2.0)
    again, hit = solver_cache.cached_nlpsol("s", "ipopt", nlp, opts, None, keep=True, functions=derivatives)
    assert hit and again is first and made == [1]
    plain, hit = solver_cache.cached_nlpsol("s", "ipopt", nlp, opts, None, keep=True)
    assert not hit and plain is not first


def test_a_replan_from_another_state_with_the_nominal_scaling_has_the_same_solver(small):
    """Only bounds carry the initial state: with the nominal NLP's scaling and
    orbit targets, an NLP from another state and guess is the same function."""
    case, su, nlp = small
    options = {"ipopt.print_level": 0}
    key = solver_cache.solver_key(nlp.nlp, "ipopt", options)
    x_init, x_guess = su.x_guess[:, 3], 1.1 * su.x_guess
    own = build_nlp(case, su.model, x_init, x_guess, su.lam_guess_n, su.x_orbit)
    assert solver_cache.solver_key(own.nlp, "ipopt", options) != key
    shared = build_nlp(case, su.model, x_init, x_guess, su.lam_guess_n, su.x_orbit, scales=nlp.scales)
    assert solver_cache.solver_key(shared.nlp, "ipopt", options) == key
    assert not np.array_equal(shared.lbg, nlp.lbg)
