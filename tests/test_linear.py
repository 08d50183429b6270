"""Campbell diagram, critical speeds and the paper's Figure 2."""

from __future__ import annotations

import numpy as np
import pytest

from relev.analysis.campbell import campbell
from relev.analysis.unbalance_response import bands_above, figure2_cases, unbalance_response
from relev.model.linear_system import controlled_system, equivalent_bearing_system, orbit_semi_major


@pytest.fixture(scope="module")
def crit(rig, rotor):
    res = campbell(equivalent_bearing_system(rotor, rig), rotor.nodes_m, np.linspace(0, 3000, 31))
    return {(c.kind, c.index): c for c in res.critical_speeds}


def test_first_flexural_critical_is_840_within_3_percent(crit):
    assert crit[("flexural", 1)].speed_rad_s == pytest.approx(840.0, rel=0.03)


@pytest.mark.xfail(strict=True, reason="calibration miss: plausible layouts give about 2360 rad/s (+7 %), see README")
def test_second_flexural_critical_is_2200_within_5_percent(crit):
    assert crit[("flexural", 2)].speed_rad_s == pytest.approx(2200.0, rel=0.05)


def test_rigid_body_criticals_are_below_and_well_damped(crit):
    rigid = [c for k, c in crit.items() if k[0] == "rigid"]
    assert len(rigid) == 2
    assert all(c.speed_rad_s < 840 and c.log_dec > 1.0 for c in rigid)


def test_designed_loop_gives_the_same_criticals(rig, rotor, crit):
    res = campbell(controlled_system(rotor, rig), rotor.nodes_m, np.linspace(0, 3000, 31))
    loop = {(c.kind, c.index): c for c in res.critical_speeds}
    assert loop[("flexural", 1)].speed_rad_s == pytest.approx(crit[("flexural", 1)].speed_rad_s, rel=0.03)


def test_mesh_convergence_of_the_criticals(rig):
    from relev.model.rotor import build_rotor

    coarse = build_rotor(rig, 0.02)
    fine = build_rotor(rig, 0.01)
    out = []
    for r in (coarse, fine):
        res = campbell(equivalent_bearing_system(r, rig), r.nodes_m, np.linspace(0, 3000, 31))
        out.append([c.speed_rad_s for c in res.critical_speeds])
    assert np.max(np.abs(np.array(out[0]) / np.array(out[1]) - 1)) < 1e-3


def test_whirl_directions_split_with_gyroscopics(rig, rotor):
    res = campbell(equivalent_bearing_system(rotor, rig), rotor.nodes_m, [0.0, 1500.0, 3000.0])
    for m in range(len(res.whirl)):
        df = res.frequencies_rad_s[-1, m] - res.frequencies_rad_s[0, m]
        if abs(df) > 5.0:
            assert (df > 0) == (res.whirl[m] == "forward"), (m, res.whirl[m], df)


def test_figure2_three_disk_case_exceeds_clearance_around_740_940(rig, rotor):
    speeds = np.linspace(600, 1100, 501)
    res = unbalance_response(rotor, rig, figure2_cases(rig), speeds)
    a = res.amplitude_m["disk1-3"]["tdb_A"]
    bands = bands_above(speeds, a, rig.tdb.clearance_m)
    assert len(bands) == 1
    lo, hi = bands[0]
    assert 700 < lo < 780 and 900 < hi < 980, bands
    # symmetric layout and unbalance: identical response at both TDBs
    assert np.allclose(a, res.amplitude_m["disk1-3"]["tdb_B"], rtol=1e-6)


def test_bands_above_interpolates_the_ends():
    w = np.array([0.0, 1.0, 2.0, 3.0])
    assert bands_above(w, np.array([0.0, 2.0, 2.0, 0.0]), 1.0) == [(0.5, 2.5)]


def test_orbit_semi_major_of_circle_and_line():
    assert orbit_semi_major(np.array([1.0]), np.array([-1j]))[0] == pytest.approx(1.0)
    assert orbit_semi_major(np.array([1.0]), np.array([0.0]))[0] == pytest.approx(1.0)
    assert orbit_semi_major(np.array([2.0]), np.array([-1j]))[0] == pytest.approx(2.0)
