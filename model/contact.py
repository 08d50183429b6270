"""Rotor–TDB line contact: compliance ``h(f)`` (paper eq. 10) and its inverse.

The penetration under a normal force ``f`` is

``h(f) = a f (2/3 + ln(B / f))``

with, in the standard (Roark/Radzimovsky) form for a cylinder of length
``l`` pressed into a cylindrical seat, ``a = 2 (1 - nu^2) / (pi E l)`` and
``B = 8 E R l / 2.15^2`` (``R`` the TDB radius). The paper prints ``(1 - nu)``
and the clearance ``q_t`` in place of ``R``; that form is kept as
``form="paper"`` (the paper's eq. 10 as printed, Section 4).

``h`` grows monotonically up to ``f = B e^{-1/3}``; its inverse is found by a
bracketed Newton iteration on ``ln f``. The stored energy (``int f ds``) has
the closed form ``a f^2 / 2 (2/3 + ln(B/f) - 1/2)`` (``f h(f)`` minus
``int_0^f h``).

Examples
--------
>>> law = HertzLaw.standard(200e9, 0.3, 0.030, 0.025)
>>> round(law.force(1e-6) / 1e3, 2)
0.77
>>> round(law.compliance(law.force(5e-6)) * 1e6, 9)
5.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

C0 = 2.0 / 3.0


@nb.njit(cache=True)
def compliance(f: float, a: float, b: float) -> float:
    """Penetration (m) under normal force ``f`` (N); zero for ``f <= 0``."""
    if f <= 0.0:
        return 0.0
    return a * f * (C0 + math.log(b / f))


@nb.njit(cache=True)
def compliance_slope(f: float, a: float, b: float) -> float:
    """``dh/df`` (m/N); infinite slope at zero force is capped by the caller."""
    return a * (C0 - 1.0 + math.log(b / f))


@nb.njit(cache=True)
def invert(s: float, a: float, b: float, guess: float) -> float:
    """Force (N) giving penetration ``s`` (m): bracketed Newton on ``ln f``.

    ``guess`` warm-starts the iteration (use the previous force, or 0).
    """
    if s <= 0.0:
        return 0.0
    f_hi = b * math.exp(-1.0 / 3.0)
    if s >= compliance(f_hi, a, b):
        return f_hi
    lo = -745.0
    hi = math.log(f_hi)
    # h(f) ~ a f (C0 + ln(b/f)): a first estimate from one fixed-point step.
    if guess > 0.0 and guess < f_hi:
        x = math.log(guess)
    else:
        f0 = s / (a * (C0 + math.log(b * a / s)))
        x = math.log(min(max(f0, 1e-300), 0.5 * f_hi))
    for _ in range(60):
        f = math.exp(x)
        g = compliance(f, a, b) - s
        if g > 0.0:
            hi = x
        else:
            lo = x
        dg = compliance_slope(f, a, b) * f
        step = g / dg if dg > 0.0 else 0.0
        xn = x - step
        # a converged Newton step may round onto the bracket's end: bisecting then would
        # only creep back to the same root
        if dg > 0.0 and abs(step) < 1e-13:
            x = xn
            break
        if not (lo < xn < hi) or dg <= 0.0:
            xn = 0.5 * (lo + hi)
        if abs(xn - x) < 1e-13:
            x = xn
            break
        x = xn
    return math.exp(x)


@nb.njit(cache=True)
def energy(f: float, a: float, b: float) -> float:
    """Stored elastic energy (J) at force ``f``: ``int_0^s f ds``."""
    if f <= 0.0:
        return 0.0
    return 0.5 * a * f * f * (C0 + math.log(b / f) - 0.5)


@dataclass(frozen=True)
class HertzLaw:
    """Coefficients ``a`` (m/N) and ``b`` (N) of the compliance law."""

    a: float
    b: float
    form: str

    @classmethod
    def standard(cls, youngs_pa: float, poisson: float, length_m: float, radius_m: float) -> HertzLaw:
        return cls(
            2 * (1 - poisson**2) / (math.pi * youngs_pa * length_m),
            8 * youngs_pa * radius_m * length_m / 2.15**2,
            "standard",
        )

    @classmethod
    def paper(cls, youngs_pa: float, poisson: float, length_m: float, clearance_m: float) -> HertzLaw:
        return cls(
            2 * (1 - poisson) / (math.pi * youngs_pa * length_m),
            8 * youngs_pa * clearance_m * length_m / 2.15**2,
            "paper",
        )

    @classmethod
    def for_rig(cls, rig: object, form: str = "standard") -> HertzLaw:
        m, t = rig.material, rig.tdb  # type: ignore[attr-defined]
        if form == "standard":
            return cls.standard(m.youngs_modulus_pa, m.poisson_ratio, t.width_m, t.radius_m)
        if form == "paper":
            return cls.paper(m.youngs_modulus_pa, m.poisson_ratio, t.width_m, t.clearance_m)
        raise ValueError(f"contact form must be 'standard' or 'paper', not {form!r}")

    @property
    def max_force_n(self) -> float:
        """End of the monotone branch, ``B e^{-1/3}``."""
        return self.b * math.exp(-1.0 / 3.0)

    def compliance(self, f: float | np.ndarray) -> float | np.ndarray:
        fa = np.asarray(f, dtype=float)
        out = np.where(fa > 0, self.a * fa * (C0 + np.log(self.b / np.maximum(fa, 1e-300))), 0.0)
        return float(out) if out.ndim == 0 else out

    def force(self, penetration_m: float) -> float:
        return float(invert(float(penetration_m), self.a, self.b, 0.0))

    def tangent_stiffness(self, f: float) -> float:
        """``df/ds`` (N/m) at force ``f``."""
        return 1.0 / float(compliance_slope(f, self.a, self.b))

    def energy(self, f: float) -> float:
        return float(energy(f, self.a, self.b))
