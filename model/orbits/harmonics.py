"""Real Fourier series of a periodic signal and the maps between coefficients and samples.

A channel holds ``n_coef = 2 H + 1`` real coefficients ``[a0, a1, b1, ...,
aH, bH]`` with ``z(theta) = a0 + sum_k a_k cos(k theta) + b_k sin(k theta)``,
``theta`` the rotor angle. Harmonic ``k`` as a complex amplitude is ``Z_k =
a_k - j b_k``, so that ``z = Re(Z_k e^{j k theta})``, the convention of
:meth:`relev.model.unbalance.Unbalance.phasor`.

Examples
--------
>>> import numpy as np
>>> b = FourierBasis(harmonics=3, samples=16)
>>> c = np.array([0.5, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0])
>>> z = b.synthesis @ c
>>> bool(np.allclose(b.analysis @ z, c))
True
>>> complex(b.to_complex(c)[2])
-2j
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class FourierBasis:
    """``harmonics`` harmonics sampled at ``samples`` equally spaced angles of one revolution."""

    harmonics: int
    samples: int
    synthesis: np.ndarray = field(init=False, repr=False)
    """``(samples, n_coef)``: coefficients to samples."""
    analysis: np.ndarray = field(init=False, repr=False)
    """``(n_coef, samples)``: samples to coefficients (exact for a band-limited signal)."""
    angular: np.ndarray = field(init=False, repr=False)
    """``(n_coef, n_coef)``: the coefficients of ``dz/dtheta``."""

    def __post_init__(self) -> None:
        h, n = self.harmonics, self.samples
        if n < 2 * h + 1:
            raise ValueError(f"{n} samples cannot resolve {h} harmonics (need at least {2 * h + 1})")
        theta = self.angles_rad
        e = np.ones((n, 2 * h + 1))
        p = np.full((2 * h + 1, n), 1.0 / n)
        d = np.zeros((2 * h + 1, 2 * h + 1))
        for k in range(1, h + 1):
            e[:, 2 * k - 1] = np.cos(k * theta)
            e[:, 2 * k] = np.sin(k * theta)
            p[2 * k - 1] = 2.0 / n * np.cos(k * theta)
            p[2 * k] = 2.0 / n * np.sin(k * theta)
            # d/dtheta (a cos + b sin) = k b cos - k a sin
            d[2 * k - 1, 2 * k] = k
            d[2 * k, 2 * k - 1] = -k
        object.__setattr__(self, "synthesis", e)
        object.__setattr__(self, "analysis", p)
        object.__setattr__(self, "angular", d)

    @property
    def n_coef(self) -> int:
        return 2 * self.harmonics + 1

    @property
    def angles_rad(self) -> np.ndarray:
        return 2.0 * np.pi * np.arange(self.samples) / self.samples

    def to_complex(self, c: np.ndarray) -> np.ndarray:
        """Complex amplitudes ``Z_0 .. Z_H`` (last axis) of coefficients ``c`` (last axis ``n_coef``)."""
        c = np.asarray(c)
        z = np.empty((*c.shape[:-1], self.harmonics + 1), dtype=complex)
        z[..., 0] = c[..., 0]
        z[..., 1:] = c[..., 1::2] - 1j * c[..., 2::2]
        return z

    def from_complex(self, z: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_complex` (the imaginary part of ``Z_0`` is dropped)."""
        z = np.asarray(z)
        c = np.empty((*z.shape[:-1], self.n_coef))
        c[..., 0] = z[..., 0].real
        c[..., 1::2] = z[..., 1:].real
        c[..., 2::2] = -z[..., 1:].imag
        return c

    def evaluate(self, c: np.ndarray, theta_rad: float | np.ndarray) -> np.ndarray:
        """Values of coefficients ``c`` (last axis ``n_coef``) at one angle, or at each of an array of
        angles (a last axis of that length)."""
        t = np.asarray(theta_rad, dtype=float)
        kt = np.arange(1, self.harmonics + 1) * t[..., None]
        rows = np.empty((*t.shape, self.n_coef))
        rows[..., 0] = 1.0
        rows[..., 1::2] = np.cos(kt)
        rows[..., 2::2] = np.sin(kt)
        return np.asarray(c) @ rows.T


def complex_block(g: np.ndarray) -> np.ndarray:
    """Real ``(2 m, 2 n)`` matrix acting on ``(a, b)`` pairs as the complex ``(m, n)`` gain ``g`` acts on ``a - j b``.

    Rows and columns are ordered channel-major: ``[a_1, b_1, a_2, b_2, ...]``.
    """
    m, n = g.shape
    out = np.empty((2 * m, 2 * n))
    out[0::2, 0::2] = g.real
    out[0::2, 1::2] = g.imag
    out[1::2, 0::2] = -g.imag
    out[1::2, 1::2] = g.real
    return out
