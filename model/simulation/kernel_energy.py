"""The energy terms of one simulator step, compiled into it: the work of every force over the
step and, for the sampled audit, the residual of the step's own energy identity.

Newmark's average-acceleration rule conserves a discrete energy exactly: over one step,
``dT + dU = W - D``, with ``dT = (v1 + v0)' M (v1 - v0) / 2`` and
``dU = (q1 + q0)' K (q1 - q0) / 2`` (``K`` the symmetric stiffness), ``W`` the work of each force
at the average of its values at the step's ends over the step's displacement (the circulatory
force's among them) and ``D = h vm' C0 vm`` (``vm`` the mean velocity; the gyroscopic part is
skew and does no work). The full audit sums every term over the run; the sampled audit checks
the identity on recorded steps alone (one in ``SAMPLED_LONG_STEP_EVERY`` in free and rub
stretches), without the two banded quadratic forms at every step.
:func:`relev.model.simulation.kernel.run_steps` inlines both (``inline="always"``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from relev.model.simulation.banded import dia_quad, dia_quad_sym, padded_dot
from relev.model.simulation.kernel_layout import E_AMB, E_CIRC, E_DISS, E_DIST, E_FRIC, E_GRAV, E_NORMAL, E_PISTON, E_UNB


@nb.njit(cache=True, inline="always")
def step_work(
    exo: np.ndarray,
    k: int,
    e_idx: np.ndarray,
    e_val: np.ndarray,
    exo_group: np.ndarray,
    dq: np.ndarray,
    y: np.ndarray,
    y_old: np.ndarray,
    f_old: np.ndarray,
    f_new: np.ndarray,
    fn_old: np.ndarray,
    fn_new: np.ndarray,
    fat_old: np.ndarray,
    fat_new: np.ndarray,
    n_ax: int,
    wk: np.ndarray,
) -> None:
    """The work (J) over step ``k`` of the unbalance and disturbance forces (columns of ``exo``
    acting through ``e_idx, e_val`` on the displacement ``dq``), the AMB forces, the contact
    forces' normal and friction parts and the TDB actuators, each at the average of its values
    at the step's ends, into their slots of ``wk``."""
    for e in range(exo.shape[1]):
        g = 0.5 * (exo[k, e] + exo[k + 1, e])
        if g == 0.0:
            continue
        wk[E_UNB if exo_group[e] == 0 else E_DIST] += g * padded_dot(e_idx, e_val, e, dq)
    for kx in range(n_ax):
        wk[E_AMB] += 0.5 * (f_old[kx] + f_new[kx]) * (y[kx] - y_old[kx])
    n_tdb = fn_old.shape[0] // 2
    for j in range(n_tdb):
        ir = n_ax + 2 * j
        it = n_ax + 2 * n_tdb + 2 * j
        for d in range(2):
            dd = (y[ir + d] - y_old[ir + d]) - (y[it + d] - y_old[it + d])
            ftot = 0.5 * (f_old[n_ax + 2 * j + d] + f_new[n_ax + 2 * j + d])
            fnor = 0.5 * (fn_old[2 * j + d] + fn_new[2 * j + d])
            wk[E_NORMAL] += fnor * dd
            wk[E_FRIC] += (ftot - fnor) * dd
            wk[E_PISTON] += 0.5 * (fat_old[2 * j + d] + fat_new[2 * j + d]) * (y[it + d] - y_old[it + d])


@nb.njit(cache=True, inline="always")
def dissipation_and_circulatory(
    h: float,
    damp0: np.ndarray,
    circ: np.ndarray,
    q: np.ndarray,
    qn: np.ndarray,
    dq: np.ndarray,
    vm: np.ndarray,
    bw: int,
    wk: np.ndarray,
) -> None:
    """The damping's dissipation and the circulatory force's work (J) over a step of ``h`` from
    ``q`` to ``qn`` (displacement ``dq``) at the mean velocity ``vm`` (overwritten), into ``wk``."""
    wk[E_DISS] = h * dia_quad_sym(damp0, vm, bw)
    for i in range(q.shape[0]):
        vm[i] = 0.5 * (qn[i] + q[i])
    wk[E_CIRC] = -dia_quad(circ, vm, dq, bw)


@nb.njit(cache=True, inline="always")
def identity_residual(
    mass: np.ndarray,
    stiff: np.ndarray,
    q: np.ndarray,
    qn: np.ndarray,
    v: np.ndarray,
    vn: np.ndarray,
    bw: int,
    wk: np.ndarray,
    d: np.ndarray,
    s: np.ndarray,
) -> float:
    """``|dT + dU - W + D|`` of a step from ``q, v`` to ``qn, vn`` with its terms in ``wk``,
    relative to the sum of the terms' magnitudes (``d, s`` work space)."""
    n = q.shape[0]
    for i in range(n):
        d[i] = vn[i] - v[i]
        s[i] = vn[i] + v[i]
    kinetic = 0.5 * dia_quad(mass, d, s, bw)
    for i in range(n):
        d[i] = qn[i] - q[i]
        s[i] = qn[i] + q[i]
    elastic = 0.5 * dia_quad(stiff, d, s, bw)
    residual = kinetic + elastic + wk[E_DISS]
    gross = abs(kinetic) + abs(elastic) + abs(wk[E_DISS])
    for e in (E_UNB, E_DIST, E_GRAV, E_AMB, E_PISTON, E_FRIC, E_NORMAL, E_CIRC):
        residual -= wk[e]
        gross += abs(wk[e])
    return abs(residual) / max(gross, 1e-300)
