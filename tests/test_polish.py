"""The closing solve's bounds: each node's contact read from a point and fixed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from relev.ocp.case import load_case
from relev.ocp.polish import contact_at_nodes, fixed_contact_bounds
from relev.ocp.problem import build_nlp
from relev.ocp.recover import initial_guess
from relev.ocp.start import prepare


@pytest.fixture(scope="module")
def guess(rig, rotor, sim_model):
    case = dataclasses.replace(load_case("m22g", rig), horizon_revolutions=2, contact_intervals_per_revolution=24)
    su = prepare(case, rig, rotor, sim_model)
    nlp = build_nlp(case, su.model, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    return nlp, initial_guess(nlp, su)


def test_touching_nodes_close_their_gap_and_the_others_lose_their_force(guess):
    nlp, z = guess
    touching = contact_at_nodes(nlp, z)
    # the guess starts in the rub at TDB-B and leaves it within the window
    assert touching[1, 0] and not touching[:, -1].any() and not touching[0].any()
    lbx, ubx, lbg, ubg = fixed_contact_bounds(nlp, z)
    gap_rows = np.flatnonzero(nlp.row_group == "contact gap")
    for k in range(nlp.layout.n_nodes):
        rows = gap_rows[nlp.row_node[gap_rows] == k]
        forces = nlp.layout.control(k, "lam")
        for j in range(2):
            if touching[j, k]:
                assert lbg[rows[j]] == ubg[rows[j]] == 0.0
                assert ubx[forces[j]] == nlp.ubx[forces[j]] and lbx[forces[j]] == 0.0
            else:
                assert ubx[forces[j]] == lbx[forces[j]] == 0.0
                assert ubg[rows[j]] == nlp.ubg[rows[j]]
    assert np.all(np.isinf(ubg[nlp.comp_rows])) and np.all(np.isinf(lbg[nlp.comp_rows]))
    # nothing else moves
    others = np.setdiff1d(np.arange(len(lbg)), np.r_[gap_rows, nlp.comp_rows])
    assert np.array_equal(lbg[others], nlp.lbg[others]) and np.array_equal(ubg[others], nlp.ubg[others])
