"""The harmonic-balance Jacobian as the identity less a low-rank term, and its solves.

The residual ``Z - G W(Z) - E`` has the Jacobian ``I - G dW/dZ``. Its
low-rank part comes from the nonlinear inputs ``W``, which are fewer than
the channels ``Z``, and of which only those whose laws respond somewhere on
the orbit enter (a command that saturates, a TDB in contact, the AMB law).
With ``k`` such input coefficients the Jacobian is ``I - U V``, ``U`` of
``k`` columns, and a solve takes one ``k x k`` factorisation (Woodbury's
identity) instead of one of the whole system; a bordered system (a fold
search, a continuation step) takes ``k + 2``.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> u, v = 0.1 * rng.standard_normal((6, 2)), rng.standard_normal((2, 6))
>>> jac = LowRankJacobian(u, v)
>>> r = rng.standard_normal(6)
>>> bool(np.allclose(jac.dense() @ jac.solve(r), r))
True
>>> b, c, rhs = rng.standard_normal(6), rng.standard_normal(6), rng.standard_normal(7)
>>> a = np.block([[jac.dense(), b[:, None]], [c[None, :], np.zeros((1, 1))]])
>>> bool(np.allclose(a @ jac.solve_bordered(b, c, 0.0, rhs), rhs))
True
"""

from __future__ import annotations

import numba as nb
import numpy as np
from scipy.linalg.lapack import dgetrf, dgetrs


class LowRankJacobian:
    """``J = I - u v`` with ``u`` of shape ``(n, k)`` and ``v`` of shape ``(k, n)``; ``vu``, the product
    ``v u``, where it is known (it is formed otherwise)."""

    def __init__(self, u: np.ndarray, v: np.ndarray, vu: np.ndarray | None = None) -> None:
        self.u = u
        self.v = v
        self._vu = v @ u if vu is None else vu
        self._lu: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def n(self) -> int:
        return self.u.shape[0]

    @property
    def rank(self) -> int:
        return self.u.shape[1]

    def dense(self) -> np.ndarray:
        """The Jacobian as a matrix."""
        return np.eye(self.n) - self.u @ self.v

    def solve(self, r: np.ndarray) -> np.ndarray:
        """``x`` with ``J x = r``: ``x = r + u (I - v u)^-1 v r``."""
        if self.rank == 0:
            return np.array(r, dtype=float)
        if self._lu is None:
            self._lu = _factor(np.eye(self.rank) - self._vu)
        return r + self.u @ _lu_solve(self._lu, self.v @ r)

    def solve_bordered(self, b: np.ndarray, c: np.ndarray, d: float, rhs: np.ndarray) -> np.ndarray:
        """``x`` (``n + 1``) with ``[[J, b], [c', d]] x = rhs``.

        The bordered matrix is ``I + P Q`` with ``P = [[-u, b, 0], [0, 0, 1]]``
        and ``Q = [[v, 0], [0, 1], [c', d - 1]]``, so the solve factors
        ``I + Q P``, of size ``k + 2``; its determinant is the bordered
        matrix's, so it stays regular through a fold of the branch.
        """
        k = self.rank
        cap = np.zeros((k + 2, k + 2))
        cap[:k, :k] = np.eye(k) - self._vu
        cap[:k, k] = self.v @ b
        cap[k, k] = 1.0
        cap[k, k + 1] = 1.0
        cap[k + 1, :k] = -(c @ self.u)
        cap[k + 1, k] = c @ b
        cap[k + 1, k + 1] = d
        top, last = rhs[:-1], rhs[-1]
        qr = np.concatenate([self.v @ top, [last, c @ top + (d - 1.0) * last]])
        z = _lu_solve(_factor(cap), qr)
        x = np.empty(self.n + 1)
        x[:-1] = top - (-(self.u @ z[:k]) + b * z[k])
        x[-1] = last - z[k + 1]
        return x


def _factor(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # as numpy's solve: an exactly singular matrix raises, a non-finite one gives non-finite solutions;
    # LAPACK is called directly, without scipy's wrappers (a good part of a solve of this size)
    lu, piv, info = dgetrf(a)
    if info < 0 or np.any(np.diag(lu) == 0.0):
        raise np.linalg.LinAlgError("singular matrix")
    return lu, piv


def _lu_solve(factors: tuple[np.ndarray, np.ndarray], b: np.ndarray) -> np.ndarray:
    x, _ = dgetrs(*factors, b)
    return x


@nb.njit(cache=True)
def active_inputs(jz: np.ndarray, jv: np.ndarray) -> np.ndarray:
    """Indices of the inputs whose sampled derivatives ``jz``, ``jv`` (``N x n_w x n_z``) are not all zero."""
    ns, nw, nz = jz.shape
    keep = np.zeros(nw, dtype=np.bool_)
    for lw in range(nw):
        for s in range(ns):
            for j in range(nz):
                if jz[s, lw, j] != 0.0 or jv[s, lw, j] != 0.0:
                    keep[lw] = True
                    break
            if keep[lw]:
                break
    return np.flatnonzero(keep)


@nb.njit(cache=True)
def input_rows(pe, pd, speed, jz, jv, active, out, used):
    """``out`` (``len(active) n_coef x n_z n_coef``): the rows of ``dW/dZ`` on coefficients for the
    ``active`` inputs, from the samples' derivatives; ``used[a, j]`` says whether input ``active[a]``
    depends on channel ``j`` at all (the other blocks are zero and skipped)."""
    ns, _, nz = jz.shape
    nc = pe.shape[0]
    out[:, :] = 0.0
    used[:, :] = False
    ez = np.empty(ns)
    ev = np.empty(ns)
    for a in range(active.shape[0]):
        lw = active[a]
        for j in range(nz):
            rate = False
            for s in range(ns):
                ez[s] = jz[s, lw, j]
                ev[s] = jv[s, lw, j]
                used[a, j] = used[a, j] or ez[s] != 0.0 or ev[s] != 0.0
                rate = rate or ev[s] != 0.0
            if not used[a, j]:
                continue
            for c in range(nc):
                for b in range(nc):
                    acc = 0.0
                    if rate:
                        for s in range(ns):
                            acc += pe[c, b, s] * ez[s] + speed * pd[c, b, s] * ev[s]
                    else:
                        # the rate term is zero at every sample (a law of the displacement alone)
                        for s in range(ns):
                            acc += pe[c, b, s] * ez[s]
                    out[a * nc + c, j * nc + b] = acc


def harmonic_blocks(gain: np.ndarray, n_coef: int) -> bool:
    """Whether ``gain`` (channel-major blocks of ``n_coef`` coefficients) couples only the coefficients
    of one harmonic, as the gain of a time-invariant linear system does."""
    h = (np.arange(n_coef) + 1) // 2
    same = h[:, None] == h[None, :]
    blocks = gain.reshape(gain.shape[0] // n_coef, n_coef, gain.shape[1] // n_coef, n_coef)
    return bool(np.all(np.where(same[None, :, None, :], 0.0, blocks) == 0.0))


@nb.njit(cache=True)
def row_gain_product(rows, used, gain, active, out):
    """``out = rows G_A`` (``k x k``, ``G_A`` the columns of ``gain`` of the ``active`` inputs), using
    that ``rows`` is zero outside its ``used`` channel blocks and that ``gain`` couples only the
    coefficients of one harmonic (constant, cosine and sine of each)."""
    na, nz = used.shape
    nc = rows.shape[0] // max(na, 1)
    out[:, :] = 0.0
    for a in range(na):
        for j in range(nz):
            if not used[a, j]:
                continue
            for c in range(nc):
                r = a * nc + c
                for a2 in range(na):
                    col0 = active[a2] * nc
                    for c2 in range(nc):
                        # the coefficients of c2's harmonic: the constant alone, or its cosine and sine
                        lo = 0 if c2 == 0 else 2 * ((c2 + 1) // 2) - 1
                        hi = 1 if c2 == 0 else lo + 2
                        acc = 0.0
                        for b in range(lo, hi):
                            acc += rows[r, j * nc + b] * gain[j * nc + b, col0 + c2]
                        out[r, a2 * nc + c2] += acc
