"""Hertz line-contact law and its inverse (paper eq. 10)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from relev.model.contact import HertzLaw, compliance_slope, invert

STANDARD = HertzLaw.standard(200e9, 0.3, 0.030, 0.025)


@pytest.mark.parametrize("pen_um,force_kn", [(1, 0.77), (5, 4.45), (10, 9.52), (20, 20.5)])
def test_reference_table(pen_um, force_kn):
    assert STANDARD.force(pen_um * 1e-6) / 1e3 == pytest.approx(force_kn, rel=5e-3)


def test_tangent_stiffness_near_10_um_is_about_1e9():
    k = STANDARD.tangent_stiffness(STANDARD.force(10e-6))
    assert 0.8e9 < k < 1.3e9


@settings(max_examples=200, deadline=None)
@given(f=st.floats(1e-3, 1e6))
def test_inverse_round_trips(f):
    for law in (STANDARD, HertzLaw.paper(200e9, 0.3, 0.030, 0.4e-3)):
        s = law.compliance(f)
        assert law.force(s) == pytest.approx(f, rel=1e-9)


@settings(max_examples=200, deadline=None)
@given(s1=st.floats(1e-12, 1e-4), s2=st.floats(1e-12, 1e-4))
def test_force_is_monotone_in_penetration(s1, s2):
    """Monotone to the inversion's tolerance: Hypothesis found penetrations one
    ulp apart (1e-12 m) whose forces come out in the wrong order by 1e-15."""
    lo, hi = sorted((s1, s2))
    assert STANDARD.force(lo) <= STANDARD.force(hi) * (1.0 + 1e-12)


@settings(max_examples=100, deadline=None)
@given(f=st.floats(1.0, 5e4))
def test_energy_is_the_integral_of_force_over_penetration(f):
    # d(energy)/ds = f  <=>  d(energy)/df = f * dh/df
    d = f * 1e-6
    de = STANDARD.energy(f + d) - STANDARD.energy(f - d)
    ds = STANDARD.compliance(f + d) - STANDARD.compliance(f - d)
    assert de / ds == pytest.approx(f, rel=1e-5)


def test_no_force_without_penetration():
    assert STANDARD.force(0.0) == 0.0
    assert STANDARD.force(-1e-6) == 0.0


def test_paper_form_is_stiffer_than_the_standard_form():
    paper = HertzLaw.paper(200e9, 0.3, 0.030, 0.4e-3)
    assert paper.force(5e-6) > STANDARD.force(5e-6)
    assert math.isclose(paper.a / STANDARD.a, (1 - 0.3) / (1 - 0.3**2))


def test_a_warm_started_inversion_ends_on_the_root_to_rounding():
    """Started near its answer, as the simulator's Newton iteration starts it (from the last
    step's force), the inversion ends within rounding of the force whose compliance is ``s``:
    a converged step that rounds onto the bracket's end does not bisect away and creep back
    (a creep that ends up to 1e-13 from the root)."""
    a, b = STANDARD.a, STANDARD.b
    worst = 0.0
    for f in np.geomspace(10.0, 2e4, 200):
        s = STANDARD.compliance(f)
        for rel in (-1e-2, -1e-4, -1e-6, 1e-6, 1e-4, 1e-2):
            got = invert(s, a, b, f * (1.0 + rel))
            # the residual in penetration over the slope is the force's error
            worst = max(worst, abs((STANDARD.compliance(got) - s) / compliance_slope(got, a, b)) / got)
    assert worst < 1e-14
