"""The modally reduced rotor against the full FE model."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.reduction_check import reduction_report
from model.reduction import reduce_rotor
from model.symbolic import reduced_functions


@pytest.fixture(scope="module")
def report(rig, rotor):
    return reduction_report(rotor, rig, response_speeds=np.linspace(10.0, 3000.0, 150))


def test_frequencies_below_3000_match_within_half_a_percent(report):
    assert report["frequency_error_max"] < 5e-3
    for key, c in report["frequency_checks"].items():
        assert c["same_count"], key


def test_unbalance_response_at_the_tdbs(rig, rotor, report):
    # below 2000 rad/s the reduced response is within 2 %; the worst case over 0-3000
    # sits on the nearly undamped second flexural peak and is reported, not hidden
    low = reduction_report(rotor, rig, response_speeds=np.linspace(10.0, 2000.0, 100))
    assert low["unbalance_response_error_max"] < 0.02
    assert report["unbalance_response_error_max"] < 0.05


def test_static_correction_improves_the_tdb_engaged_frequencies(rig, rotor):
    with_static = reduction_report(rotor, rig, cutoff_rad_s=3000.0, speeds_rad_s=[0.0], response_speeds=[500.0])
    without = reduction_report(
        rotor, rig, speeds_rad_s=[0.0], response_speeds=[500.0], reduced=reduce_rotor(rotor, rig, 3000.0, stations=())
    )
    key = "equivalent_tdb_engaged_at_0_rad_s"
    assert with_static["frequency_checks"][key]["max_relative_error"] < without["frequency_checks"][key]["max_relative_error"]


def test_reduced_matrices_as_arrays_and_casadi(rig, rotor):
    red = reduce_rotor(rotor, rig)
    fns = reduced_functions(red, rig)
    n = red.n_dof
    assert red.M.shape == (n, n) and np.allclose(red.M, np.eye(n), atol=1e-9)
    q = np.random.default_rng(0).normal(size=n) * 1e-5
    v = np.random.default_rng(1).normal(size=n) * 1e-3
    f = np.random.default_rng(2).normal(size=n)
    acc = np.array(fns["acceleration"](q, v, f, 500.0)).ravel()
    expected = np.linalg.solve(red.M, f - (red.C + 500.0 * red.G) @ v - (red.K + 500.0 * red.circulatory()) @ q)
    assert np.allclose(acc, expected)
