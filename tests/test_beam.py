"""Timoshenko element and assembly: textbook benchmarks, properties, mesh convergence."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from relev.model.beam import BeamSection, element_matrices
from relev.model.lumped import annulus_inertia, rigid_body_matrices

# Friswell, Penny, Garvey, Lees (2010), Examples 5.9.1 and 5.9.2.
# 650.41 rad/s is the first torsional mode (it does not move with speed or with
# the bearing stiffness); the lateral FE model has no torsion, so it is checked
# separately below with a torsion-only model of the same rotor.
FRISWELL = {
    1.0e6: {0: [86.66, 86.66, 274.31, 274.31, 716.78], 4000: [85.39, 87.80, 251.78, 294.71, 600.18]},
    0.8e6: {0: [82.65, 86.66, 254.52, 274.31, 679.49], 4000: [82.33, 86.86, 239.64, 287.25, 583.49]},
}
TORSIONAL = 650.41


def friswell_rotor(kyy: float, n_el: int = 6):
    sec = BeamSection(0.05, 0.0, 211e9, 81.2e9, 7810.0)
    length = 1.5 / n_el
    n = (n_el + 1) * 4
    m = np.zeros((n, n))
    k = np.zeros((n, n))
    g = np.zeros((n, n))
    for e in range(n_el):
        me, ke, ge = element_matrices(sec, length)
        s = slice(4 * e, 4 * e + 8)
        m[s, s] += me
        k[s, s] += ke
        g[s, s] += ge
    for z, d in ((0.5, 0.28), (1.0, 0.35)):
        node = round(z / length)
        md, ip, idd = annulus_inertia(d / 2, 0.025, 0.07, 7810.0)
        mb, gb = rigid_body_matrices(md, ip, idd)
        s = slice(4 * node, 4 * node + 4)
        m[s, s] += mb
        g[s, s] += gb
    for node in (0, n_el):
        k[4 * node, 4 * node] += 1e6
        k[4 * node + 1, 4 * node + 1] += kyy
    return m, k, g


def lateral_frequencies(m, k, g, rpm, count):
    w = rpm * 2 * np.pi / 60
    n = m.shape[0]
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(m, k), -np.linalg.solve(m, w * g)]])
    ev = np.linalg.eigvals(a)
    return np.sort(ev.imag[ev.imag > 1e-6])[:count]


@pytest.mark.parametrize("kyy", sorted(FRISWELL))
@pytest.mark.parametrize("rpm", [0, 4000])
def test_friswell_examples(kyy, rpm):
    ref = np.array(FRISWELL[kyy][rpm])
    got = lateral_frequencies(*friswell_rotor(kyy), rpm, len(ref))
    assert np.max(np.abs(got / ref - 1)) < 1e-3, (got, ref)


def test_friswell_torsional_mode_is_the_speed_independent_entry():
    """650.41 rad/s of the book's table is torsion: a torsion model of the same rotor gives it."""
    g_mod, rho, d, n_el = 81.2e9, 7810.0, 0.05, 6
    length = 1.5 / n_el
    j = np.pi * d**4 / 32
    n = n_el + 1
    m = np.zeros((n, n))
    k = np.zeros((n, n))
    for e in range(n_el):
        k[e : e + 2, e : e + 2] += g_mod * j / length * np.array([[1, -1], [-1, 1]])
        m[e : e + 2, e : e + 2] += rho * j * length / 6 * np.array([[2, 1], [1, 2]])
    for z, dd in ((0.5, 0.28), (1.0, 0.35)):
        _, ip, _ = annulus_inertia(dd / 2, 0.025, 0.07, rho)
        m[round(z / length), round(z / length)] += ip
    w = np.sqrt(np.abs(sla.eigh(k, m, eigvals_only=True)))
    assert abs(w[1] / TORSIONAL - 1) < 2e-3


def test_mesh_convergence_of_the_friswell_rotor():
    coarse = lateral_frequencies(*friswell_rotor(1e6, 6), 4000, 6)
    fine = lateral_frequencies(*friswell_rotor(1e6, 12), 4000, 6)
    finer = lateral_frequencies(*friswell_rotor(1e6, 24), 4000, 6)
    # differences shrink with refinement and are already small at 6 elements
    assert np.max(np.abs(fine / finer - 1)) < np.max(np.abs(coarse / finer - 1)) + 1e-12
    assert np.max(np.abs(coarse / finer - 1)) < 5e-3


sections = st.builds(
    BeamSection,
    outer_diameter_m=st.floats(0.01, 0.2),
    inner_diameter_m=st.just(0.0),
    youngs_modulus_pa=st.floats(50e9, 300e9),
    shear_modulus_pa=st.floats(20e9, 120e9),
    density_kg_m3=st.floats(1000, 9000),
)


@settings(max_examples=40, deadline=None)
@given(sec=sections, length=st.floats(0.005, 0.5), bore=st.floats(0.0, 0.9))
def test_element_matrix_properties(sec, length, bore):
    sec = BeamSection(
        sec.outer_diameter_m,
        bore * sec.outer_diameter_m,
        sec.youngs_modulus_pa,
        max(sec.shear_modulus_pa, sec.youngs_modulus_pa / 2.9),
        sec.density_kg_m3,
    )
    m, k, g = element_matrices(sec, length)
    assert np.allclose(m, m.T, rtol=1e-12, atol=1e-12 * np.abs(m).max())
    assert np.allclose(k, k.T, rtol=1e-12, atol=1e-12 * np.abs(k).max())
    assert np.allclose(g, -g.T, atol=1e-12 * np.abs(g).max())
    assert np.linalg.eigvalsh(m).min() > 0
    ek = np.linalg.eigvalsh(k)
    assert ek.min() > -1e-9 * ek.max()
    # exactly four rigid-body modes (two translations, two tilts) in the null space of k
    assert np.sum(ek < 1e-9 * ek.max()) == 4
    # mass conservation: a uniform translation carries rho A L
    r = np.zeros(8)
    r[[0, 4]] = 1.0
    assert np.isclose(r @ m @ r, sec.density_kg_m3 * sec.area_m2 * length, rtol=1e-12)


@settings(max_examples=20, deadline=None)
@given(h=st.floats(0.005, 0.05))
def test_assembled_rig_mass_and_inertia_are_conserved_by_the_mesh(rig, h):
    from relev.model.rotor import build_rotor

    rotor = build_rotor(rig, max_element_length_m=h)
    assert np.isclose(rotor.translational_mass_kg(), rig.assembly_mass_kg(), rtol=1e-10)
    # moment of inertia about the drive end from the rigid tilt mode
    tilt = rotor.rigid_modes()[:, 1]
    expected = sum(b.mass_kg * b.position_m**2 + b.diametral_kg_m2 for b in rig.bodies)
    sec = rig.sections[0]
    a = np.pi / 4 * sec.outer_diameter_m**2
    i_sec = np.pi / 64 * sec.outer_diameter_m**4
    rho, length = rig.material.density_kg_m3, rig.shaft_length_m
    expected += rho * a * length**3 / 3 + rho * i_sec * length
    assert np.isclose(tilt @ rotor.M @ tilt, expected, rtol=1e-9)
    assert np.allclose(rotor.G, -rotor.G.T)
