"""Harmonic balance of a linear system closed through sampled nonlinear laws, solved by Newton's method.

A problem has ``n_z`` output channels ``z`` and ``n_w`` nonlinear inputs
``w``. Its linear part maps the inputs' Fourier coefficients to the
outputs' (:meth:`HarmonicBalance.gain`), and an external response ``E`` is
linear in one parameter (the unbalance mass, a forcing amplitude). The
residual is ``Z - G W(Z) - E``: the inputs ``W`` come from sampling ``z``
and ``dz/dt`` over one period, evaluating the laws at each sample and
projecting back (alternating frequency-time), and so does their exact
Jacobian.

:class:`relev.model.orbits.balance.OrbitProblem` is the rotor on its AMBs and
TDBs; the tests also close a single-degree-of-freedom clearance oscillator.

Examples
--------
A linear oscillator ``x'' + 0.1 x' + x = p cos(t)`` (no nonlinear input):

>>> import numpy as np
>>> class Linear(HarmonicBalance):
...     def gain(self, speed):
...         return np.zeros((self.n_unknowns, 0))
...     def external(self, speed, p):
...         e = np.zeros((1, self.basis.n_coef))
...         e[0, 1:3] = [(1 - speed**2), 0.1 * speed]
...         e[0, 1:3] /= (1 - speed**2) ** 2 + (0.1 * speed) ** 2
...         return p * e, e
...     def laws(self, speed):
...         return lambda z, zd: (np.zeros((0, z.shape[1])), np.zeros((z.shape[1], 0, 1)), np.zeros((z.shape[1], 0, 1)))
>>> pb = Linear(FourierBasis(1, 8), np.ones(1))
>>> round(float(np.hypot(*pb.solve(1.0, 2.0).coef[0, 1:3])), 6)
20.0
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from relev.model.orbits.harmonics import FourierBasis
from relev.model.orbits.jacobian import LowRankJacobian, active_inputs, harmonic_blocks, input_rows, row_gain_product

NEWTON_TOL = 1e-9
"""Converged when the scaled residual is below this."""
MAX_NEWTON = 40
STALL_STEPS = 8
"""Newton gives up after this many steps in a row that its line search could not make decrease the residual."""

Laws = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""``(z, zdot)`` sampled ``(n_z, n)`` -> ``w`` ``(n_w, n)`` and its Jacobians in ``z`` and ``zdot``, each ``(n, n_w, n_z)``."""


@dataclass
class PeriodicSolution:
    """Coefficients ``coef`` (``n_z x n_coef``, SI) of a periodic solution at ``speed_rad_s`` and ``mass_kg``
    (the external response's parameter)."""

    speed_rad_s: float
    mass_kg: float
    coef: np.ndarray
    converged: bool
    iterations: int
    residual: float
    problem: Any = field(repr=False)

    def samples(self, n: int = 256) -> np.ndarray:
        """Channel values at ``n`` angles of one period, ``(n_z, n)``."""
        theta = 2 * np.pi * np.arange(n) / n
        return self.problem.basis.evaluate(self.coef, theta)


@dataclass
class _Evaluation:
    """One residual evaluation, kept to give its Jacobian when that is asked for next."""

    key: tuple
    law: Any
    r: np.ndarray
    dr_dm: np.ndarray
    jz: np.ndarray
    jv: np.ndarray
    greal: np.ndarray
    jacobian: LowRankJacobian | None = None


class HarmonicBalance:
    """The residual, its Jacobian and Newton's method; subclasses give the system.

    Parameters
    ----------
    basis
        Harmonics kept and samples per period.
    channel_scale
        ``(n_z,)`` unit of each channel: the unknowns are the coefficients divided by it.
    """

    def __init__(self, basis: FourierBasis, channel_scale: np.ndarray) -> None:
        self.basis = basis
        self.n_z = len(channel_scale)
        self.scale = np.repeat(np.asarray(channel_scale, dtype=float), basis.n_coef)
        self._gains: dict[tuple[float, bytes], tuple[np.ndarray, bool]] = {}
        self._last: _Evaluation | None = None
        # the projections of a sampled gain onto coefficient pairs, for the input
        # and for its rate (per rad/s): analysis[c, s] times synthesis[s, b]
        ed = basis.synthesis @ basis.angular
        self._pe = np.ascontiguousarray(basis.analysis[:, None, :] * basis.synthesis.T[None, :, :])
        self._pd = np.ascontiguousarray(basis.analysis[:, None, :] * ed.T[None, :, :])

    # --- the system ---------------------------------------------------------

    def gain(self, speed_rad_s: float) -> np.ndarray:
        """``(n_z n_coef, n_w n_coef)``: the linear part on real coefficients, channel-major; a function
        of the speed alone (what the solves derive from it is kept per speed)."""
        raise NotImplementedError

    def external(self, speed_rad_s: float, mass_kg: float) -> tuple[np.ndarray, np.ndarray]:
        """``(n_z, n_coef)`` external response and its derivative in the parameter."""
        raise NotImplementedError

    def laws(self, speed_rad_s: float) -> Any:
        """The nonlinear laws at this speed: a :data:`Laws` callable, or an object with ``evaluate``."""
        raise NotImplementedError

    def orbit(
        self, y: np.ndarray, speed_rad_s: float, mass_kg: float, converged: bool, iterations: int, residual: float
    ) -> PeriodicSolution:
        c = (y * self.scale).reshape(self.n_z, self.basis.n_coef)
        return PeriodicSolution(float(speed_rad_s), float(mass_kg), c, converged, iterations, residual, self)

    # --- solving ------------------------------------------------------------

    @property
    def n_unknowns(self) -> int:
        return self.n_z * self.basis.n_coef

    def residual(
        self, y: np.ndarray, speed_rad_s: float, mass_kg: float, jacobian: bool = True
    ) -> tuple[np.ndarray, LowRankJacobian | None, np.ndarray]:
        """Scaled residual at scaled coefficients ``y``, its Jacobian in ``y`` (None without ``jacobian``)
        and its derivative in the parameter (per 1e-3 of its unit: per g of mass)."""
        law = self.laws(speed_rad_s)
        key = (float(speed_rad_s), float(mass_kg), y.tobytes())
        # Newton's line search and the continuation's tangent ask again, for the Jacobian,
        # at the point just evaluated: the last evaluation is kept and completed
        memo = self._last
        if memo is None or memo.key != key or memo.law is not law:
            memo = self._last = self._evaluate(y, speed_rad_s, mass_kg, law, key)
        if not jacobian:
            return memo.r, None, memo.dr_dm
        if memo.jacobian is None:
            memo.jacobian = self._jacobian(speed_rad_s, memo)
        return memo.r, memo.jacobian, memo.dr_dm

    def _evaluate(self, y: np.ndarray, speed_rad_s: float, mass_kg: float, law: Any, key: tuple) -> _Evaluation:
        b = self.basis
        nz, nc = self.n_z, b.n_coef
        c = (y * self.scale).reshape(nz, nc)
        z = c @ b.synthesis.T
        zdot = speed_rad_s * (c @ b.angular.T) @ b.synthesis.T
        w, jz, jv = (law.evaluate if hasattr(law, "evaluate") else law)(z, zdot)
        wc = w @ b.analysis.T
        greal = self.gain(speed_rad_s)
        ext, d_ext = self.external(speed_rad_s, mass_kg)
        r = (c - (greal @ wc.ravel()).reshape(nz, nc) - ext).ravel() / self.scale
        dr_dm = -(d_ext.ravel() / self.scale) * 1e-3
        return _Evaluation(key, law, r, dr_dm, jz, jv, greal)

    def _jacobian(self, speed_rad_s: float, ev: _Evaluation) -> LowRankJacobian:
        nz, nc = self.n_z, self.basis.n_coef
        act = active_inputs(ev.jz, ev.jv)
        k = len(act) * nc
        rows = np.empty((k, nz * nc))
        used = np.empty((len(act), nz), dtype=bool)
        input_rows(self._pe, self._pd, float(speed_rad_s), ev.jz, ev.jv, act, rows, used)
        # J = I - S^-1 G D S in the scaled unknowns (S the scales): u = S^-1 G_A, v = D_A S, v u = D_A G_A
        u, by_harmonic = self._scaled_gain(float(speed_rad_s), ev.greal, act)
        vu = None
        if by_harmonic:
            vu = np.empty((k, k))
            row_gain_product(rows, used, ev.greal, act, vu)
        return LowRankJacobian(u, rows * self.scale[None, :], vu)

    def _scaled_gain(self, speed_rad_s: float, greal: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, bool]:
        """``S^-1 G_A`` (the columns of the active inputs of the gain ``greal`` at ``speed_rad_s``, divided
        by the scales), and whether ``G`` couples only the coefficients of one harmonic; kept per speed
        and input set."""
        key = (speed_rad_s, active.tobytes())
        if key not in self._gains:
            if len(self._gains) > 64:
                self._gains.clear()
            nc = self.basis.n_coef
            cols = (active[:, None] * nc + np.arange(nc)[None, :]).ravel()
            self._gains[key] = (greal[:, cols] / self.scale[:, None], harmonic_blocks(greal, nc))
        return self._gains[key]

    def guess(self, speed_rad_s: float, mass_kg: float) -> np.ndarray:
        """The external response alone (the nonlinear inputs at zero), scaled."""
        return self.external(speed_rad_s, mass_kg)[0].ravel() / self.scale

    def newton(
        self, y0: np.ndarray, speed_rad_s: float, mass_kg: float, max_iter: int = MAX_NEWTON
    ) -> tuple[np.ndarray, bool, int, float]:
        """Damped Newton iteration at fixed speed and parameter from ``y0``; it gives up after
        ``STALL_STEPS`` steps in a row that its line search cannot make decrease the residual."""
        y = y0.copy()
        r, jac, _ = self.residual(y, speed_rad_s, mass_kg)
        norm = float(np.max(np.abs(r)))
        stalled = 0
        for it in range(1, max_iter + 1):
            if norm < NEWTON_TOL:
                return y, True, it - 1, norm
            step = jac.solve(r)
            alpha = 1.0
            # the trials need the residual alone; the Jacobian is taken where the step lands
            while True:
                yn = y - alpha * step
                rn, _, _ = self.residual(yn, speed_rad_s, mass_kg, jacobian=False)
                nn = float(np.max(np.abs(rn)))
                if nn < norm or alpha < 1e-3:
                    break
                alpha *= 0.5
            stalled = stalled + 1 if nn >= norm else 0
            y, norm = yn, nn
            if norm < NEWTON_TOL:
                return y, True, it, norm
            if stalled >= STALL_STEPS or not np.isfinite(norm) or it == max_iter:
                return y, False, it, norm
            r, jac, _ = self.residual(y, speed_rad_s, mass_kg)
        return y, norm < NEWTON_TOL, max_iter, norm

    def scaled(self, coef: np.ndarray) -> np.ndarray:
        """Scaled unknowns of coefficients ``coef`` given at this or another number of harmonics."""
        nz, nc = self.n_z, self.basis.n_coef
        out = np.zeros((nz, nc))
        k = min(nc, coef.shape[1])
        out[:, :k] = coef[:, :k]
        return out.ravel() / self.scale

    def solve(self, speed_rad_s: float, mass_kg: float, start: PeriodicSolution | np.ndarray | None = None) -> Any:
        """The solution at ``speed_rad_s`` (rad/s) and ``mass_kg``, by Newton from ``start``
        (a solution, scaled coefficients, or by default :meth:`guess`)."""
        if start is None:
            y0 = self.guess(speed_rad_s, mass_kg)
        elif isinstance(start, PeriodicSolution):
            y0 = self.scaled(start.coef)
        else:
            y0 = np.asarray(start, dtype=float)
        y, ok, it, res = self.newton(y0, speed_rad_s, mass_kg)
        return self.orbit(y, speed_rad_s, mass_kg, ok, it, res)
