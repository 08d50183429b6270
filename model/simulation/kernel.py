"""Compiled time-stepping core of the high-fidelity simulator.

Average-acceleration Newmark (trapezoidal) on the mechanical system, whose
linear part ``S = 4M/h^2 + 2C/h + K`` is factored once per speed chunk
(block-tridiagonal LU of the FE node blocks, or a stored inverse for small
dense reduced models). Every
nonlinear force — the AMB force law on each control axis and the Hertz
contact with friction at each TDB — is found exactly at the end of the step
by a small Newton iteration on those forces alone, using the condensed
compliance ``W = Y S^-1 B``, started from their quadratic extrapolation over
the last two steps. The controller and actuator lag are integrated
with the same trapezoidal rule, so the current at the end of the step is an
affine function of the axis displacement (piecewise, through the saturation).

All work terms are accumulated with the trapezoidal averages that make the
discrete energy balance of Newmark exact, so the energy audit checks the
implementation, not the integrator.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from relev.model.simulation.banded import block_solve, dense_solve, dia_matvec2, padded_dot
from relev.model.simulation.kernel_energy import dissipation_and_circulatory, identity_residual, step_work
from relev.model.simulation.kernel_layout import (
    AMB_GAP_EXCEEDED,
    AUDIT_FULL,
    AUDIT_OFF,
    AUDIT_SAMPLED,
    CONTACT_CHANGED,
    E_CHECKED,
    E_GRAV,
    E_STEP_MAX,
    N_TDB_STATS,
    NEAR_CONTACT,
    NEWTON_FAILED,
    NONFINITE,
    OK,
    P_AMB_LIMIT,
    P_CT,
    P_CTE,
    P_ENERGY,
    P_FBLOCK,
    P_GUARD,
    P_KTE,
    P_STRETCH,
    P_STROKE,
    P_WP,
    SAMPLED_LONG_STEP_EVERY,
    STRETCH_ALL,
    STRETCH_FREE,
    STRETCH_RUB,
)
from relev.model.simulation.kernel_parts import contact_changed, near_contact, newton_update, piston_step, record_row
from relev.model.simulation.nonlinear_forces import nonlinear_forces


# reassociation and contraction, not the no-NaN/no-inf assumptions: the non-finite check must stay
@nb.njit(cache=True, fastmath={"reassoc", "contract", "nsz", "arcp"})
def run_steps(
    n_steps: int,
    h: float,
    t0: float,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    dia: np.ndarray,
    bw: int,
    blk_l: np.ndarray,
    blk_ui: np.ndarray,
    blk_g: np.ndarray,
    sinv: np.ndarray,
    zt: np.ndarray,
    y_idx: np.ndarray,
    y_val: np.ndarray,
    f_grav: np.ndarray,
    e_idx: np.ndarray,
    e_val: np.ndarray,
    exo_group: np.ndarray,
    exo: np.ndarray,
    ctrl_z: np.ndarray,
    ctrl_phi: np.ndarray,
    ctrl_gam: np.ndarray,
    ctrl_c: np.ndarray,
    ctrl_d: float,
    act_a: float,
    act_b: float,
    cur: np.ndarray,
    usat: np.ndarray,
    u_add: np.ndarray,
    tdb_dofs: np.ndarray,
    axis_tdb: np.ndarray,
    piston: np.ndarray,
    demand: np.ndarray,
    p_ext: np.ndarray,
    follow: np.ndarray,
    f_nl: np.ndarray,
    lam: np.ndarray,
    par: np.ndarray,
    out_idx: np.ndarray,
    out_val: np.ndarray,
    rec: np.ndarray,
    rec_every: int,
    rec_start: int,
    acc: np.ndarray,
    newton_tol: float,
    stats: np.ndarray,
) -> tuple[int, int, int]:
    """Advance ``n_steps``; returns ``(status, steps done, records written)``.

    Arrays ``q, v, a, ctrl_z, cur, usat, piston, demand, f_nl, lam`` hold the
    state and are updated in place. ``stats`` accumulates Newton iterations
    (total, max) and, per TDB (:data:`N_TDB_STATS` slots),
    time in contact, last and first contact time, peak contact force and the
    peak of the first contact episode, resolved at every step. A free
    stretch (``par[P_STRETCH]``) stops with ``NEAR_CONTACT`` after the first
    step that ends :func:`near_contact`, a rub stretch with
    ``CONTACT_CHANGED`` after the first step that ends
    :func:`contact_changed` on the TDBs in contact at the start, both with
    the guard ``par[P_GUARD]``. ``exo``, ``u_add``, ``p_ext`` and
    ``follow`` are tabulated at ``n_steps + 1`` instants (start included).
    ``dia`` holds mass, damping (with the gyroscopic part), circulatory,
    damping (without it) and symmetric stiffness matrices in diagonal storage;
    ``par[P_ENERGY]`` is the energy audit (``AUDIT_*``; ``acc`` its sums);
    ``blk_*`` are the block factors of ``S`` (empty to use ``sinv`` instead);
    ``zt`` is ``(S^-1 B)'``; ``y_idx, y_val`` and ``e_idx, e_val`` are the
    sparse rows of the output map and the columns of the exogenous force
    distribution, ``out_idx, out_val`` those of the recorded rows of ``q``
    (index -1 pads).
    """
    n = q.shape[0]
    n_ax = cur.shape[0]
    n_tdb = lam.shape[0]
    m = f_nl.shape[0]
    ny = y_idx.shape[0]
    nc = ctrl_phi.shape[0]
    n_exo = e_idx.shape[0]
    mass = dia[0]
    damp = dia[1]
    circ = dia[2]
    damp0 = dia[3]
    stiff = dia[4]
    audit = int(par[P_ENERGY])
    wk = np.zeros(E_CHECKED)
    a0 = 4.0 / (h * h)
    a1 = 2.0 / h
    a2 = 4.0 / h
    rhs = np.empty(n)
    tmp = np.empty(n)
    tmp2 = np.empty(n)
    qs = np.empty(n)
    qn = np.empty(n)
    vn = np.empty(n)
    y_old = np.zeros(ny)
    yd_old = np.zeros(ny)
    w = np.zeros((ny, m))
    for r in range(ny):
        for l in range(y_idx.shape[1]):
            i = y_idx[r, l]
            if i < 0:
                break
            y_old[r] += y_val[r, l] * q[i]
            yd_old[r] += y_val[r, l] * v[i]
            for c in range(m):
                w[r, c] += y_val[r, l] * zt[c, i]
    ys = np.empty(ny)
    y = np.empty(ny)
    yd = np.empty(ny)
    fnew = f_nl.copy()
    f_prev = f_nl.copy()
    f_prev2 = f_nl.copy()
    fres = np.empty(m)
    jac_y = np.zeros((m, ny))
    jac = np.empty((m, m))
    rows = np.empty(m, dtype=np.int64)
    lam_new = lam.copy()
    cur_new = cur.copy()
    usat_new = usat.copy()
    fn_old = np.zeros(2 * n_tdb)
    fn_new = np.zeros(2 * n_tdb)
    u0 = np.empty(n_ax)
    ug = np.empty(n_ax)
    ibase = np.empty(n_ax)
    zpre = np.empty((n_ax, nc))
    pist_new = np.empty_like(piston)
    dem_new = np.empty_like(demand)
    fat_old = np.zeros(2 * n_tdb)
    fat_new = np.zeros(2 * n_tdb)
    kte, cte, stroke, fblock, wp = par[P_KTE], par[P_CTE], par[P_STROKE], par[P_FBLOCK], par[P_WP]
    pa = (1.0 - 0.5 * h * wp) / (1.0 + 0.5 * h * wp)
    pb = 0.5 * h * wp / (1.0 + 0.5 * h * wp)
    coefficients = (stroke, pa, pb, kte, cte, wp, fblock)
    command = np.empty(n_ax)
    # actuator force at the start of the chunk, for the work average
    for j in range(n_tdb):
        for d in range(2):
            pdot = wp * (demand[2 * j + d] - piston[2 * j + d])
            fat_old[2 * j + d] = kte * piston[2 * j + d] + cte * pdot
    # normal contact force at the start
    for j in range(n_tdb):
        if lam[j] > 0.0:
            ir = n_ax + 2 * j
            it = n_ax + 2 * n_tdb + 2 * j
            dx = y_old[ir] - y_old[it]
            dy = y_old[ir + 1] - y_old[it + 1]
            r = math.sqrt(dx * dx + dy * dy)
            fn_old[2 * j] = -lam[j] * dx / r
            fn_old[2 * j + 1] = -lam[j] * dy / r
    n_rec = 0
    amb_limit = par[P_AMB_LIMIT]
    guard = par[P_GUARD]
    stretch = par[P_STRETCH]
    held = lam > 0.0
    check_every = rec_every if stretch == STRETCH_ALL else rec_every * SAMPLED_LONG_STEP_EVERY
    for k in range(n_steps):
        t1 = t0 + (k + 1) * h
        # --- TDB pistons: follow law on the rotor position predicted at the step end
        piston_step(
            follow[k + 1],
            p_ext[k + 1],
            y_old,
            yd_old,
            h,
            n_ax,
            piston,
            demand,
            axis_tdb,
            coefficients,
            dem_new,
            pist_new,
            fat_new,
        )
        # --- linear predictor
        for i in range(n):
            tmp[i] = a0 * q[i] + a2 * v[i] + a[i]
            tmp2[i] = a1 * q[i] + v[i]
        dia_matvec2(mass, tmp, damp, tmp2, bw, rhs)
        for i in range(n):
            rhs[i] += f_grav[i]
        for e in range(n_exo):
            g = exo[k + 1, e]
            if g != 0.0:
                for l in range(e_idx.shape[1]):
                    i = e_idx[e, l]
                    if i < 0:
                        break
                    rhs[i] += e_val[e, l] * g
        for j in range(n_tdb):
            rhs[tdb_dofs[2 * j]] += fat_new[2 * j]
            rhs[tdb_dofs[2 * j + 1]] += fat_new[2 * j + 1]
        if blk_l.shape[0] > 0:
            block_solve(blk_l, blk_ui, blk_g, rhs, qs)
        else:
            dense_solve(sinv, rhs, qs)
        for r in range(ny):
            ys[r] = padded_dot(y_idx, y_val, r, qs)
        # --- controller and actuator: affine in the end-of-step axis position
        for kx in range(n_ax):
            xo = y_old[kx]
            u = 0.0
            g = ctrl_d
            for c in range(nc):
                s = 0.0
                for c2 in range(nc):
                    s += ctrl_phi[c, c2] * ctrl_z[kx, c2]
                s += ctrl_gam[c] * xo
                zpre[kx, c] = s
                u += ctrl_c[c] * s
                g += ctrl_c[c] * ctrl_gam[c]
            u0[kx] = u + u_add[k + 1, kx]
            ug[kx] = g
            ibase[kx] = act_a * cur[kx] + act_b * usat[kx]
        # --- Newton on the nonlinear forces, from their extrapolation over the last two steps
        if k > 1:
            for c in range(m):
                fnew[c] = 3.0 * (f_nl[c] - f_prev[c]) + f_prev2[c]
        elif k > 0:
            for c in range(m):
                fnew[c] = 2.0 * f_nl[c] - f_prev[c]
        converged = False
        it_count = 0
        for it in range(40):
            it_count = it + 1
            for r in range(ny):
                s = ys[r]
                for c in range(m):
                    s += w[r, c] * fnew[c]
                y[r] = s
                yd[r] = a1 * (s - y_old[r]) - yd_old[r]
            nonlinear_forces(y, yd, n_ax, n_tdb, u0, ug, ibase, act_b, lam, par, fres, jac_y, lam_new, cur_new, usat_new, fn_new)
            err = 0.0
            scale = 1.0
            for c in range(m):
                fres[c] = fnew[c] - fres[c]
                err = max(err, abs(fres[c]))
                scale = max(scale, abs(fnew[c]))
            if err <= newton_tol * scale:
                converged = True
                break
            if not newton_update(jac_y, w, n_ax, n_tdb, lam_new, fres, fnew, jac, rows):
                break
        stats[0] += it_count
        if it_count > stats[1]:
            stats[1] = it_count
        if not converged:
            return NEWTON_FAILED, k, n_rec
        # --- commit the step
        for i in range(n):
            qn[i] = qs[i]
        for c in range(m):
            fc = fnew[c]
            if fc != 0.0:
                for i in range(n):
                    qn[i] += zt[c, i] * fc
        # one sum is non-finite when any term is
        total = 0.0
        w_grav = 0.0
        for i in range(n):
            dq = qn[i] - q[i]
            vn[i] = a1 * dq - v[i]
            anew = a0 * dq - a2 * v[i] - a[i]
            total += qn[i] + anew
            w_grav += f_grav[i] * dq
            tmp[i] = dq
            tmp2[i] = 0.5 * (vn[i] + v[i])
            a[i] = anew
        if not math.isfinite(total):
            return NONFINITE, k, n_rec
        # --- work terms, trapezoidal averages (exact energy identity of Newmark)
        recorded = (rec_start + k + 1) % rec_every == 0
        checked = audit == AUDIT_SAMPLED and (rec_start + k + 1) % check_every == 0
        for e in range(E_CHECKED):
            wk[e] = 0.0
        step_work(exo, k, e_idx, e_val, exo_group, tmp, y, y_old, f_nl, fnew, fn_old, fn_new, fat_old, fat_new, n_ax, wk)
        if audit != AUDIT_OFF:
            wk[E_GRAV] = w_grav
        if audit == AUDIT_FULL or checked:
            dissipation_and_circulatory(h, damp0, circ, q, qn, tmp, tmp2, bw, wk)
        if checked:
            acc[E_CHECKED] += 1.0
            acc[E_STEP_MAX] = max(acc[E_STEP_MAX], identity_residual(mass, stiff, q, qn, v, vn, bw, wk, tmp, tmp2))
        for e in range(E_CHECKED):
            acc[e] += wk[e]
        for i in range(n):
            q[i] = qn[i]
            v[i] = vn[i]
        for kx in range(n_ax):
            for c in range(nc):
                z = zpre[kx, c] + ctrl_gam[c] * y[kx]
                ctrl_z[kx, c] = z
            cur[kx] = cur_new[kx]
            usat[kx] = usat_new[kx]
        for c in range(m):
            f_prev2[c] = f_prev[c]
            f_prev[c] = f_nl[c]
            f_nl[c] = fnew[c]
        for j in range(n_tdb):
            lam[j] = lam_new[j]
            b = 2 + N_TDB_STATS * j
            if lam[j] > 0.0:
                stats[b] += h
                stats[b + 1] = t1
                if stats[b + 2] < 0.0:
                    stats[b + 2] = t1
                if lam[j] > stats[b + 3]:
                    stats[b + 3] = lam[j]
                if stats[b + 5] == 0.0:
                    stats[b + 5] = 1.0
                if stats[b + 5] == 1.0 and lam[j] > stats[b + 4]:
                    stats[b + 4] = lam[j]
            elif stats[b + 5] == 1.0:
                stats[b + 5] = 2.0
        for i in range(2 * n_tdb):
            piston[i] = pist_new[i]
            demand[i] = dem_new[i]
            fat_old[i] = fat_new[i]
            fn_old[i] = fn_new[i]
        for r in range(ny):
            yd_old[r] = yd[r]
            y_old[r] = y[r]
        # --- checks and recording
        for kx in range(n_ax):
            if abs(y[kx]) >= amb_limit:
                return AMB_GAP_EXCEEDED, k + 1, n_rec
        if recorded and n_rec < rec.shape[0]:
            for kx in range(n_ax):
                command[kx] = u0[kx] + ug[kx] * y[kx]
            record_row(
                rec[n_rec], t1, y, lam, f_nl, cur, command, u_add[k + 1], piston, demand, fat_old, out_idx, out_val, q, it_count
            )
            n_rec += 1
        if stretch == STRETCH_FREE and near_contact(y, yd, lam, n_ax, par[P_CT], guard, h):
            return NEAR_CONTACT, k + 1, n_rec
        if stretch == STRETCH_RUB and contact_changed(y, yd, lam, held, n_ax, par[P_CT], guard, h):
            return CONTACT_CHANGED, k + 1, n_rec
    return OK, n_steps, n_rec
