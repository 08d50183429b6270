"""The contact-free orbit a robustness sample returns to, against the simulator's run of that sample."""

import numpy as np
import pytest

from relev.model.orbits.balance import MAP_PHASES_DEG, OrbitProblem
from relev.model.orbits.margin import free_orbit_margin
from relev.model.simulation.assembly import load_models
from relev.model.simulation.runner import SimOptions
from relev.model.unbalance import Unbalance
from relev.ocp.case import load_case
from relev.ocp.free_orbit import rates_by_margin, sample_margin
from relev.ocp.perturbation import Perturbation, perturbed_rub

OPT = SimOptions(step_s=1e-5, energy_audit="off", progress=False)


@pytest.fixture(scope="module")
def models():
    return load_models()


def _sample(models, case_name: str, seed: int, index: int):
    rig, rotor, _ = models
    case = load_case(case_name, rig)
    p = Perturbation.draw(seed, index, len(case.unbalance.disks), case.revolution_s)
    sm, ub, into = perturbed_rub(p, case, rig, rotor, OPT)
    # the largest rotor-to-ring distance over the revolution before the blow, per TDB, over the clearance
    ch = into.run.channels
    t, blow = ch["time_s"], case.disturbance.start_s
    last = (t > blow - case.revolution_s) & (t <= blow)
    simulated = [ch[f"tdb_{n}_relative_radius_m"][last].max() / rig.tdb.clearance_m for n in sm.tdb_names]
    return case, sm, ub, np.array(simulated)


def test_a_given_unbalance_is_the_equal_mass_problem_where_the_masses_are_equal(models):
    rig, _, sm = models
    names = [d.name for d in rig.disks]
    ub = Unbalance.on_disks(rig, dict.fromkeys(names, 22e-3), dict(zip(names, MAP_PHASES_DEG)))
    given = OrbitProblem(sm, unbalance=ub).solve(1170.0, 1.0)
    equal = OrbitProblem(sm).solve(1170.0, 22e-3)
    assert given.converged and equal.converged
    assert np.max(np.abs(given.coef - equal.coef)) <= 1e-9 * np.max(np.abs(equal.coef))


def test_the_margin_of_a_perturbed_sample_is_its_simulated_orbit_before_the_blow(models):
    """24 g, seed 0, sample 0: mass, phase, friction, AMB coefficient and
    support stiffness all perturbed; its run is contact-free before the blow
    (measured: within 2e-4 relative at both TDBs)."""
    case, sm, ub, simulated = _sample(models, "m24g", 0, 0)
    assert simulated.max() < 1.0
    m = free_orbit_margin(sm, ub, case.speed_rad_s)
    assert m.exists and m.stable
    np.testing.assert_allclose(m.radius_over_clearance, simulated, rtol=2e-3)


def test_a_sample_without_a_contact_free_orbit_is_told_apart(models):
    """24 g, seed 0, sample 16: the orbit without contact would pass ring A's
    clearance (1.07), and the simulated run touches a ring before any blow."""
    case, sm, ub, simulated = _sample(models, "m24g", 0, 16)
    row = sample_margin(sm, ub, case.speed_rad_s)
    assert row["free_orbit_ratio"] is None and not row["free_orbit"]["exists"]
    assert max(row["free_orbit"]["radius_over_clearance"]) > 1.0
    assert simulated.max() >= 1.0


def test_rates_by_margin_count_every_sample_in_rub_once():
    ratios = (0.5, 0.89, 0.91, 0.99, None)
    rows = [{"rub": True, "free_orbit_ratio": r, "a_success": r is not None and r < 0.9, "a_peak_N": 1e3} for r in ratios]
    rows.append({"rub": False, "message": ""})
    rows.append({"rub": True, "a_success": True, "a_peak_N": 1e3})  # a row from a study without margins
    bands = rates_by_margin(rows, ["a"])
    assert [v["a"]["samples_in_rub"] for v in bands.values()] == [2, 1, 2]
    assert [v["a"]["successes"] for v in bands.values()] == [2, 0, 0]


def test_the_summary_and_the_results_index_give_the_bands(tmp_path):
    """A study's summary carries the bands, and the results index shows them per case."""
    import json

    from relev.ocp.robustness import Robustness
    from relev.results_index import write_index

    arms = ("release_and_hold", "tdb_together", "tdb_staggered", "tdb_staggered_amb_sync")
    rows = [
        {
            "index": k,
            "rub": True,
            "message": "",
            "free_orbit_ratio": r,
            **{f"{a}_success": ok for a in arms},
            **{f"{a}_peak_N": 1e3 for a in arms},
        }
        for k, (r, ok) in enumerate([(0.7, True), (0.8, True), (0.93, False), (None, False)])
    ]
    summary = Robustness("m24g", 0, rows).summary()
    bands = summary["by_free_orbit_margin"]
    assert [v["release_and_hold"]["successes"] for v in bands.values()] == [2, 0, 0]
    assert [v["release_and_hold"]["samples_in_rub"] for v in bands.values()] == [2, 1, 1]
    (tmp_path / "robustness").mkdir()
    (tmp_path / "robustness" / "robustness_m24g.json").write_text(json.dumps(summary))
    alone = Robustness("m24g", 0, rows, ("mass",)).summary()
    (tmp_path / "robustness" / "robustness_m24g_mass.json").write_text(json.dumps(alone))
    text = write_index(tmp_path).read_text()
    assert "| m24g | below 0.90 | 2 / 2 | 2 / 2 |" in text and "| m24g | 0.95 or more, or none | 0 / 1 | 0 / 1 |" in text
    assert "| m24g | mass | 4 / 4 | 50 % [15, 85] | 2 of 2 / 0 of 1 / 0 of 1 | 50 % [15, 85] |" in text


def test_a_study_without_margins_gives_no_bands():
    assert rates_by_margin([{"rub": True, "a_success": True, "a_peak_N": 1e3}], ["a"]) == {}
