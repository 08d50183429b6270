"""Parts of the simulator's time step, compiled into it: the contact guards, the TDB pistons,
the Newton update of the nonlinear forces, the recorded row.

:func:`relev.model.simulation.kernel.run_steps` inlines the last three
(``inline="always"``), so the step's arithmetic is what it would be written
out in place.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from relev.model.simulation.banded import padded_dot, small_solve


@nb.njit(cache=True)
def near_contact(y: np.ndarray, yd: np.ndarray, lam: np.ndarray, n_ax: int, clearance: float, guard: float, h: float) -> bool:
    """Whether a TDB is in contact, or its gap is below ``guard`` plus four
    steps ``h`` of the rotor's approach speed towards the ring.

    ``y`` and ``yd`` are the output map's values and rates: the axis
    displacements, then the rotor and the ring positions at each TDB.
    """
    for j in range(lam.shape[0]):  # noqa: SIM110 (numba compiles the loop, not a generator)
        if lam[j] > 0.0 or gap_closing(y, yd, j, lam.shape[0], n_ax, clearance, guard, h):
            return True
    return False


@nb.njit(cache=True)
def contact_changed(
    y: np.ndarray, yd: np.ndarray, lam: np.ndarray, held: np.ndarray, n_ax: int, clearance: float, guard: float, h: float
) -> bool:
    """Whether a TDB in ``held`` (in contact at a stretch's start) has left
    contact or is about to (:func:`gap_opening`), or one not in it has come
    within the guard of :func:`near_contact`."""
    for j in range(lam.shape[0]):
        if held[j]:
            if lam[j] <= 0.0 or gap_opening(y, yd, j, lam.shape[0], n_ax, clearance, h):
                return True
        elif lam[j] > 0.0 or gap_closing(y, yd, j, lam.shape[0], n_ax, clearance, guard, h):
            return True
    return False


@nb.njit(cache=True, inline="always")
def gap_opening(y: np.ndarray, yd: np.ndarray, j: int, n_tdb: int, n_ax: int, clearance: float, h: float) -> bool:
    """Whether TDB ``j``'s penetration would be gone within four steps ``h`` at the rotor's separation speed.

    A rub stretch ends on it, so that a lift-off is stepped at the contact
    step rather than found at the end of the rub step that holds it.
    """
    r, vr = radius_and_speed(y, yd, j, n_tdb, n_ax)
    return r - clearance < 4.0 * h * max(-vr, 0.0)


@nb.njit(cache=True, inline="always")
def gap_closing(y: np.ndarray, yd: np.ndarray, j: int, n_tdb: int, n_ax: int, clearance: float, guard: float, h: float) -> bool:
    """Whether TDB ``j``'s gap is below ``guard`` plus four steps ``h`` of the rotor's approach speed."""
    r, vr = radius_and_speed(y, yd, j, n_tdb, n_ax)
    return clearance - r < guard + 4.0 * h * max(vr, 0.0)


@nb.njit(cache=True, inline="always")
def radius_and_speed(y: np.ndarray, yd: np.ndarray, j: int, n_tdb: int, n_ax: int) -> tuple[float, float]:
    """The rotor's radius relative to TDB ``j``'s ring (m) and its rate (m/s, positive outwards)."""
    ir = n_ax + 2 * j
    it = n_ax + 2 * n_tdb + 2 * j
    dx = y[ir] - y[it]
    dy = y[ir + 1] - y[it + 1]
    r = math.sqrt(dx * dx + dy * dy)
    vr = ((yd[ir] - yd[it]) * dx + (yd[ir + 1] - yd[it + 1]) * dy) / max(r, 1e-300)
    return r, vr


@nb.njit(cache=True, inline="always")
def piston_step(
    follow_row: np.ndarray,
    p_ext_row: np.ndarray,
    y_old: np.ndarray,
    yd_old: np.ndarray,
    h: float,
    n_ax: int,
    piston: np.ndarray,
    demand: np.ndarray,
    axis_tdb: np.ndarray,
    coefficients: tuple[float, float, float, float, float, float, float],
    dem_new: np.ndarray,
    pist_new: np.ndarray,
    fat_new: np.ndarray,
) -> None:
    """The TDB pistons over one step of ``h``: the demand from the follow law on the rotor position
    at the step's end, predicted from its start (``y_old``, ``yd_old``; within the stroke), the
    piston positions at its end (first-order lag, trapezoidal), and the actuator force on each
    ring (per piston axis, within the blocking force). The prediction keeps the follow law's
    error second order in the step: the position at the start alone lags the law by one step.

    ``coefficients``: stroke (m), lag factors ``pa``, ``pb``, stiffness ``kte`` (N/m), damping
    ``cte`` (N s/m), lag bandwidth ``wp`` (rad/s), blocking force (N).
    """
    stroke, pa, pb, kte, cte, wp, fblock = coefficients
    n_tdb = follow_row.shape[0]
    for j in range(n_tdb):
        ir = n_ax + 2 * j
        gx = follow_row[j] * (y_old[ir] + h * yd_old[ir]) + p_ext_row[2 * j]
        gy = follow_row[j] * (y_old[ir + 1] + h * yd_old[ir + 1]) + p_ext_row[2 * j + 1]
        rr = math.sqrt(gx * gx + gy * gy)
        if rr > stroke:
            gx *= stroke / rr
            gy *= stroke / rr
        dem_new[2 * j] = gx
        dem_new[2 * j + 1] = gy
        for d in range(2):
            idx = 2 * j + d
            pist_new[idx] = pa * piston[idx] + pb * (demand[idx] + dem_new[idx])
        # force per piston axis, limited to the blocking force
        fxa = 0.0
        fya = 0.0
        for ax in range(2):
            ex = axis_tdb[ax, 0]
            ey = axis_tdb[ax, 1]
            pp = pist_new[2 * j] * ex + pist_new[2 * j + 1] * ey
            pd = dem_new[2 * j] * ex + dem_new[2 * j + 1] * ey
            fa = kte * pp + cte * wp * (pd - pp)
            if fa > fblock:
                fa = fblock
            elif fa < -fblock:
                fa = -fblock
            fxa += fa * ex
            fya += fa * ey
        fat_new[2 * j] = fxa
        fat_new[2 * j + 1] = fya


@nb.njit(cache=True, inline="always")
def newton_update(
    jac_y: np.ndarray,
    w: np.ndarray,
    n_ax: int,
    n_tdb: int,
    lam: np.ndarray,
    fres: np.ndarray,
    fnew: np.ndarray,
    jac: np.ndarray,
    rows: np.ndarray,
) -> bool:
    """One Newton update of the nonlinear forces ``fnew`` from the residual ``fres = fnew - F``
    (``fres`` is overwritten); False if the Jacobian is singular.

    The Jacobian is ``I - (dF/dy) W`` with ``W`` the condensed compliance ``w``; ``dF/dy``
    (``jac_y``) is sparse: an AMB force depends on its own axis only, a contact force on the
    rotor and ring positions at its TDB (``lam`` > 0, the contact forces the residual was
    taken at). A TDB out of contact with a zero residual has unit rows and keeps its zero
    update: its rows are left out of the solve (``rows``, work space), which changes no
    operation on the others as long as no row below would take their pivot.
    """
    na = 0
    for r in range(n_ax):
        rows[na] = r
        na += 1
    for j in range(n_tdb):
        r = n_ax + 2 * j
        if lam[j] > 0.0 or fres[r] != 0.0 or fres[r + 1] != 0.0 or not _pivots_kept(jac_y, w, n_ax, n_tdb, lam, j):
            rows[na] = r
            rows[na + 1] = r + 1
            na += 2
    for ri in range(na):
        r = rows[ri]
        if r < n_ax:
            d = jac_y[r, r]
            for ci in range(na):
                c = rows[ci]
                jac[ri, ci] = (1.0 if r == c else 0.0) - d * w[r, c]
        else:
            j = (r - n_ax) // 2
            ir = n_ax + 2 * j
            it = n_ax + 2 * n_tdb + 2 * j
            for ci in range(na):
                c = rows[ci]
                jac[ri, ci] = (1.0 if r == c else 0.0) - _coupling(jac_y, w, r, ir, it, c)
        fres[ri] = fres[r]
    if not small_solve(jac[:na, :na], fres[:na]):
        return False
    for ri in range(na - 1, -1, -1):
        fnew[rows[ri]] -= fres[ri]
    return True


@nb.njit(cache=True, inline="always")
def _coupling(jac_y: np.ndarray, w: np.ndarray, r: int, ir: int, it: int, c: int) -> float:
    """``(dF/dy W)[r, c]`` for a contact row ``r`` at the TDB whose rotor and ring rows start at ``ir``, ``it``."""
    return jac_y[r, ir] * w[ir, c] + jac_y[r, ir + 1] * w[ir + 1, c] + jac_y[r, it] * w[it, c] + jac_y[r, it + 1] * w[it + 1, c]


@nb.njit(cache=True, inline="always")
def _pivots_kept(jac_y: np.ndarray, w: np.ndarray, n_ax: int, n_tdb: int, lam: np.ndarray, j: int) -> bool:
    """Whether the contact rows below TDB ``j``'s couple to its force by less than half its
    unit pivot, so that partial pivoting would not swap them into its place."""
    for jb in range(j + 1, n_tdb):
        if lam[jb] > 0.0:
            ir = n_ax + 2 * jb
            it = n_ax + 2 * n_tdb + 2 * jb
            for rr in range(2):
                r = ir + rr
                for c in range(n_ax + 2 * j, n_ax + 2 * j + 2):
                    if abs(_coupling(jac_y, w, r, ir, it, c)) >= 0.5:
                        return False
    return True


@nb.njit(cache=True, inline="always")
def record_row(
    row: np.ndarray,
    t1: float,
    y: np.ndarray,
    lam: np.ndarray,
    f_nl: np.ndarray,
    cur: np.ndarray,
    command: np.ndarray,
    u_add_row: np.ndarray,
    piston: np.ndarray,
    demand: np.ndarray,
    fat: np.ndarray,
    out_idx: np.ndarray,
    out_val: np.ndarray,
    q: np.ndarray,
    it_count: int,
) -> None:
    """One recorded sample: time, outputs, contact forces, nonlinear forces, per axis the current,
    command and added current, per piston axis its position, demand and force, the output rows
    of ``q`` (``out_idx, out_val``: padded sparse rows), and the step's Newton iterations (the layout of
    :func:`relev.model.simulation.result.build_channels`)."""
    row[0] = t1
    col = 1
    for block in (y, lam, f_nl):
        row[col : col + block.shape[0]] = block
        col += block.shape[0]
    # per axis: current, command, added current; per piston axis: position, demand, force
    for triple in ((cur, command, u_add_row), (piston, demand, fat)):
        n = triple[0].shape[0]
        for k in range(3):
            row[col + k : col + 3 * n : 3] = triple[k]
        col += 3 * n
    for r in range(out_idx.shape[0]):
        row[col] = padded_dot(out_idx, out_val, r, q)
        col += 1
    row[col] = it_count
