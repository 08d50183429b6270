"""Harmonic balance and continuation on a single-degree-of-freedom clearance oscillator.

``m x'' + c x' + k x + f(x) = F cos(w t)`` with a Hertz-type contact
``f = kc (|x| - g)^1.5 sign(x)`` beyond the clearance ``g``: a hardening
resonance with two folds, checked against time integration.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from relev.model.orbits.continuation import continue_orbits
from relev.model.orbits.harmonic_balance import HarmonicBalance
from relev.model.orbits.harmonics import FourierBasis, complex_block

MASS_KG, DAMPING_N_S_M, STIFFNESS_N_M = 1.0, 50.0, 1.0e6
CONTACT_N_M15, CLEARANCE_M = 4.0e8, 1.0e-4
FORCE_N_PER_UNIT = 1.0e4
"""The forcing amplitude (N) per unit of the problem's parameter; the tests use 1e-3, 10 N."""


def contact_force(x: np.ndarray) -> np.ndarray:
    return CONTACT_N_M15 * np.maximum(np.abs(x) - CLEARANCE_M, 0.0) ** 1.5 * np.sign(x)


class ClearanceOscillator(HarmonicBalance):
    def __init__(self, harmonics: int = 9) -> None:
        super().__init__(FourierBasis(harmonics, 16 * harmonics), np.full(1, CLEARANCE_M))

    def _h(self, w: float) -> complex:
        return 1.0 / (STIFFNESS_N_M - MASS_KG * w**2 + 1j * DAMPING_N_S_M * w)

    def gain(self, speed_rad_s: float) -> np.ndarray:
        nc = self.basis.n_coef
        g = np.zeros((nc, nc))
        g[0, 0] = 1.0 / STIFFNESS_N_M
        for k in range(1, self.basis.harmonics + 1):
            g[2 * k - 1 : 2 * k + 1, 2 * k - 1 : 2 * k + 1] = complex_block(np.array([[self._h(k * speed_rad_s)]]))
        return g

    def external(self, speed_rad_s: float, mass_kg: float) -> tuple[np.ndarray, np.ndarray]:
        e = np.zeros((1, self.basis.n_coef))
        h = self._h(speed_rad_s) * FORCE_N_PER_UNIT
        e[0, 1], e[0, 2] = h.real, -h.imag
        return mass_kg * e, e

    def laws(self, speed_rad_s: float):
        def evaluate(z: np.ndarray, zdot: np.ndarray):
            x = z[0]
            slope = 1.5 * CONTACT_N_M15 * np.maximum(np.abs(x) - CLEARANCE_M, 0.0) ** 0.5
            jz = -slope[:, None, None]
            return -contact_force(x)[None, :], jz, np.zeros_like(jz)

        return evaluate


def integrated_amplitude(w: float, force_n: float, x0: float, v0: float, periods: int = 40) -> float:
    """Largest |x| over the last period of a time integration started at ``(x0, v0)``."""

    def rhs(t: float, s: np.ndarray) -> list[float]:
        f = force_n * np.cos(w * t) - DAMPING_N_S_M * s[1] - STIFFNESS_N_M * s[0] - contact_force(np.array([s[0]]))[0]
        return [s[1], f / MASS_KG]

    period = 2 * np.pi / w
    sol = solve_ivp(rhs, (0.0, periods * period), [x0, v0], method="DOP853", rtol=1e-9, atol=1e-15, dense_output=True)
    t = np.linspace((periods - 1) * period, periods * period, 400)
    return float(np.abs(sol.sol(t)[0]).max())


def initial_state(orbit, w: float) -> tuple[float, float]:
    c = orbit.coef[0]
    k = np.arange(1, orbit.problem.basis.harmonics + 1)
    return float(c[0] + c[1::2].sum()), float(w * (k * c[2::2]).sum())


def amplitude(orbit) -> float:
    return float(np.abs(orbit.samples(400)[0]).max())


@pytest.fixture(scope="module")
def branch():
    pb = ClearanceOscillator()
    return pb, continue_orbits(pb, "speed", 1e-3, 800.0, 2000.0, max_step=0.5)


def test_frequency_sweep_passes_both_folds(branch):
    _, br = branch
    assert br.stopped == "reached"
    folds = [f["speed_rad_s"] for f in br.folds]
    # the hardening peak bends right to where the damping limits it, F / (c w) = 1.6e-4 m
    # at 1250 rad/s; it falls back to grazing just above the linear 1049 rad/s
    assert len(folds) == 2 and 1250 < folds[0] < 1330 and 1040 < folds[1] < 1060, folds
    peak = max(amplitude(o) for o in br.orbits)
    assert peak == pytest.approx(FORCE_N_PER_UNIT * 1e-3 / (DAMPING_N_S_M * folds[0]), rel=0.05)


@pytest.mark.parametrize("w", [900.0, 1200.0, 1500.0])
def test_upper_branch_matches_time_integration(branch, w):
    pb, br = branch
    near = max((o for o in br.orbits if abs(o.speed_rad_s - w) < 60.0), key=amplitude)
    o = pb.solve(w, 1e-3, near)
    assert o.converged
    ref = integrated_amplitude(w, FORCE_N_PER_UNIT * 1e-3, *initial_state(o, w))
    assert amplitude(o) == pytest.approx(ref, rel=1e-3)


def test_middle_branch_is_left_by_time_integration(branch):
    """Between the folds the middle branch is unstable: a run started on it leaves it."""
    pb, br = branch
    i0, i1 = br.folds[0]["index"], br.folds[1]["index"]
    middle = min(br.orbits[i0:i1], key=lambda o: abs(o.speed_rad_s - 1100.0))
    o = pb.solve(middle.speed_rad_s, 1e-3, middle)
    upper = pb.solve(middle.speed_rad_s, 1e-3, max(br.orbits[:i0], key=lambda q: -abs(q.speed_rad_s - 1100.0)))
    assert o.converged and upper.converged and amplitude(upper) > 1.05 * amplitude(o)
    ref = integrated_amplitude(o.speed_rad_s, FORCE_N_PER_UNIT * 1e-3, *initial_state(o, o.speed_rad_s), periods=120)
    assert abs(ref / amplitude(o) - 1.0) > 0.05
