"""The modally reduced rotor against the full FE model."""

from __future__ import annotations

import numpy as np
import pytest

from relev.analysis.reduction_check import reduction_report
from relev.model.reduction import reduce_rotor
from relev.model.symbolic import reduced_functions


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


def test_reduced_rotor_converges_to_the_full_one_through_impacts(rig, rotor, sim_model):
    """From the 22 g rub at TDB-B, both rings stroke one revolution half a
    turn out of phase with the rotor: both rings strike it (3.3 kN each). On the simulator
    with reduced rotors the contact peaks and first impacts approach the FE
    rotor's as the cutoff rises to the contact's own time scale (an impact
    lasts 40-60 us): at 1e5 rad/s within 0.5 %. At the OCP's 3000 rad/s they
    are off by more than 5 %, so the check can tell the models apart."""
    from relev.analysis.reduction_replay import replay_on_reductions
    from relev.analysis.tdb_schedule import ScheduleStart, TdbSchedule, rub_phases
    from relev.model.simulation.inputs import SimSetup, SpeedProfile
    from relev.ocp.case import CASE_DIR, load_case
    from relev.ocp.start import case_rub

    case = load_case(CASE_DIR / "m22g_tdb.toml", rig)
    state = case_rub(case, rig, sim_model).state
    ub = case.unbalance.unbalance(rig)
    phases = rub_phases(sim_model, state, ub, case.speed_rad_s)
    start = ScheduleStart(
        case.speed_rad_s, float(state.t_s), phases, rig.tdb.stroke_radial_m, sim_model.axis_tdb, sim_model.tdb_names
    )
    follow, inputs = TdbSchedule("stroke", ("A", "B"), 1.0, 0.0, 180.0).inputs(start)
    setup = SimSetup(0.03, SpeedProfile.constant(case.speed_rad_s), ub, True, follow=follow, inputs=inputs)
    study = replay_on_reductions(rig, rotor, sim_model, state, setup, [3000.0, 1e5]).summary()
    full = study["full"]["tdbs"]
    assert full["A"]["first_impact_peak_N"] > 1000.0 and full["B"]["peak_contact_force_N"] > 1000.0

    def worst_error(row: dict) -> float:
        return max(
            abs(row["tdbs"][n][key] / full[n][key] - 1.0)
            for n in ("A", "B")
            for key in ("peak_contact_force_N", "first_impact_peak_N")
        )

    coarse, fine = study["reduced"]
    assert worst_error(fine) < 5e-3
    assert worst_error(coarse) > 0.05
