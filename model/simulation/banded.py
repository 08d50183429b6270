"""Linear algebra of the simulator's time step: the Newmark matrix's block
factors and solves, banded products, and the small dense solve of the
nonlinear forces' Newton iteration.

The FE rotor couples only neighbouring nodes, so the Newmark matrix
``S = 4M/h^2 + 2C/h + K`` is block-tridiagonal in the nodes' 4x4 blocks
(:func:`block_factor`, :func:`block_solve`); small dense reduced models use
a stored inverse (:func:`dense_solve`). Mass, damping and circulatory
matrices are kept in diagonal storage (:func:`dia_matvec2`, :func:`dia_quad`).
"""

from __future__ import annotations

import numba as nb
import numpy as np


def block_factor(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Block LU of a block-tridiagonal matrix with 4x4 blocks (no pivoting).

    Returns ``L`` (sub-diagonal factors), ``Uinv`` (inverse diagonal blocks)
    and ``G = Uinv E`` (scaled super-diagonal blocks), each ``(N, 4, 4)``.
    The FE rotor couples only neighbouring nodes, so its Newmark matrix has
    this form; ``S`` is dominated by its SPD mass term, so no pivoting is
    needed.
    """
    nb_ = s.shape[0] // 4

    def blk(i: int, j: int) -> np.ndarray:
        return s[4 * i : 4 * i + 4, 4 * j : 4 * j + 4]

    lo = np.zeros((nb_, 4, 4))
    ui = np.zeros((nb_, 4, 4))
    g = np.zeros((nb_, 4, 4))
    u = blk(0, 0).copy()
    for i in range(nb_):
        if i > 0:
            lo[i] = blk(i, i - 1) @ ui[i - 1]
            u = blk(i, i) - lo[i] @ blk(i - 1, i)
        ui[i] = np.linalg.inv(u)
        if i < nb_ - 1:
            g[i] = ui[i] @ blk(i, i + 1)
    return lo, ui, g


@nb.njit(cache=True, fastmath=True)
def block_solve(lo: np.ndarray, ui: np.ndarray, g: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    """Solve with the factors of :func:`block_factor`; 4x4 products unrolled."""
    nb_ = lo.shape[0]
    y0, y1, y2, y3 = b[0], b[1], b[2], b[3]
    x[0], x[1], x[2], x[3] = y0, y1, y2, y3
    for i in range(1, nb_):
        o = 4 * i
        li = lo[i]
        z0 = b[o] - (li[0, 0] * y0 + li[0, 1] * y1 + li[0, 2] * y2 + li[0, 3] * y3)
        z1 = b[o + 1] - (li[1, 0] * y0 + li[1, 1] * y1 + li[1, 2] * y2 + li[1, 3] * y3)
        z2 = b[o + 2] - (li[2, 0] * y0 + li[2, 1] * y1 + li[2, 2] * y2 + li[2, 3] * y3)
        z3 = b[o + 3] - (li[3, 0] * y0 + li[3, 1] * y1 + li[3, 2] * y2 + li[3, 3] * y3)
        x[o], x[o + 1], x[o + 2], x[o + 3] = z0, z1, z2, z3
        y0, y1, y2, y3 = z0, z1, z2, z3
    w0 = w1 = w2 = w3 = 0.0
    for i in range(nb_ - 1, -1, -1):
        o = 4 * i
        u = ui[i]
        gi = g[i]
        a0, a1, a2, a3 = x[o], x[o + 1], x[o + 2], x[o + 3]
        n0 = u[0, 0] * a0 + u[0, 1] * a1 + u[0, 2] * a2 + u[0, 3] * a3
        n0 -= gi[0, 0] * w0 + gi[0, 1] * w1 + gi[0, 2] * w2 + gi[0, 3] * w3
        n1 = u[1, 0] * a0 + u[1, 1] * a1 + u[1, 2] * a2 + u[1, 3] * a3
        n1 -= gi[1, 0] * w0 + gi[1, 1] * w1 + gi[1, 2] * w2 + gi[1, 3] * w3
        n2 = u[2, 0] * a0 + u[2, 1] * a1 + u[2, 2] * a2 + u[2, 3] * a3
        n2 -= gi[2, 0] * w0 + gi[2, 1] * w1 + gi[2, 2] * w2 + gi[2, 3] * w3
        n3 = u[3, 0] * a0 + u[3, 1] * a1 + u[3, 2] * a2 + u[3, 3] * a3
        n3 -= gi[3, 0] * w0 + gi[3, 1] * w1 + gi[3, 2] * w2 + gi[3, 3] * w3
        x[o], x[o + 1], x[o + 2], x[o + 3] = n0, n1, n2, n3
        w0, w1, w2, w3 = n0, n1, n2, n3


@nb.njit(cache=True, fastmath=True)
def dense_solve(sinv: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    """``x = S^-1 b`` with a stored inverse (small, dense reduced models)."""
    n = b.shape[0]
    for i in range(n):
        row = sinv[i]
        s = 0.0
        for t in range(n):
            s += row[t] * b[t]
        x[i] = s


@nb.njit(cache=True, fastmath=True)
def dia_matvec2(d1: np.ndarray, x1: np.ndarray, d2: np.ndarray, x2: np.ndarray, bw: int, y: np.ndarray) -> None:
    """``y = A1 x1 + A2 x2`` for banded matrices in diagonal storage.

    ``d[k, i] = A[i, i + k - bw]``, zero outside the matrix.
    """
    n = y.shape[0]
    for i in range(n):
        y[i] = 0.0
    for k in range(2 * bw + 1):
        off = k - bw
        lo = max(0, -off)
        hi = min(n, n - off)
        a1 = d1[k, lo:hi]
        a2 = d2[k, lo:hi]
        b1 = x1[lo + off : hi + off]
        b2 = x2[lo + off : hi + off]
        c = y[lo:hi]
        for t in range(hi - lo):
            c[t] += a1[t] * b1[t] + a2[t] * b2[t]


@nb.njit(cache=True, fastmath=True)
def dia_quad(d: np.ndarray, x: np.ndarray, z: np.ndarray, bw: int) -> float:
    """``z' A x`` for a banded matrix in diagonal storage."""
    n = x.shape[0]
    s = 0.0
    for k in range(2 * bw + 1):
        off = k - bw
        lo = max(0, -off)
        hi = min(n, n - off)
        a = d[k, lo:hi]
        b = x[lo + off : hi + off]
        c = z[lo:hi]
        for t in range(hi - lo):
            s += c[t] * a[t] * b[t]
    return s


@nb.njit(cache=True, fastmath=True)
def dia_quad_sym(d: np.ndarray, x: np.ndarray, bw: int) -> float:
    """``x' A x`` for a symmetric banded matrix in diagonal storage, from its diagonal and upper bands."""
    n = x.shape[0]
    s = 0.0
    for i in range(n):
        s += d[bw, i] * x[i] * x[i]
    for off in range(1, bw + 1):
        a = d[bw + off, : n - off]
        b = x[off:]
        c = x[: n - off]
        p = 0.0
        for t in range(n - off):
            p += c[t] * a[t] * b[t]
        s += 2.0 * p
    return s


@nb.njit(cache=True, inline="always")
def padded_dot(idx: np.ndarray, val: np.ndarray, r: int, x: np.ndarray) -> float:
    """Row ``r`` of a matrix in padded sparse rows (index -1 pads) times ``x``."""
    s = 0.0
    for l in range(idx.shape[1]):
        i = idx[r, l]
        if i < 0:
            break
        s += val[r, l] * x[i]
    return s


@nb.njit(cache=True)
def small_solve(a: np.ndarray, b: np.ndarray) -> bool:
    """Solve ``a x = b`` in place (``b`` becomes ``x``) by partial pivoting."""
    n = a.shape[0]
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(a[i, k]) > abs(a[p, k]):
                p = i
        if a[p, k] == 0.0:
            return False
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
            b[k], b[p] = b[p], b[k]
        for i in range(k + 1, n):
            l = a[i, k] / a[k, k]
            if l != 0.0:
                for j in range(k, n):
                    a[i, j] -= l * a[k, j]
                b[i] -= l * b[k]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= a[i, j] * b[j]
        b[i] = s / a[i, i]
    return True
