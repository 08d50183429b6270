"""Compiled time-stepping core of the high-fidelity simulator.

Average-acceleration Newmark (trapezoidal) on the mechanical system, whose
linear part ``S = 4M/h^2 + 2C/h + K`` is factored once per speed chunk
(banded LU without pivoting; ``S`` is dominated by its SPD mass term). Every
nonlinear force — the AMB force law on each control axis and the Hertz
contact with friction at each TDB — is found exactly at the end of the step
by a small Newton iteration on those forces alone, using the condensed
compliance ``W = Y S^-1 B``. The controller and actuator lag are integrated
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

from model.contact import compliance_slope, energy, invert

# layout of the parameter vector ``par``
P_KM, P_CM, P_I0, P_CT, P_MU, P_RJ, P_VREG, P_HA, P_HB = range(9)
P_KTE, P_CTE, P_STROKE, P_FBLOCK, P_WP, P_OMEGA, P_AMB_LIMIT = range(9, 16)
N_PAR = 16

# energy accumulator slots
E_UNB, E_DIST, E_GRAV, E_AMB, E_PISTON, E_FRIC, E_NORMAL, E_DISS, E_CIRC = range(9)
N_ENERGY = 9

# status codes
OK, NEWTON_FAILED, NONFINITE, AMB_GAP_EXCEEDED = 0, 1, 2, 3


@nb.njit(cache=True)
def band_lu(a: np.ndarray, bw: int) -> None:
    """In-place LU without pivoting of a matrix with half-bandwidth ``bw``."""
    n = a.shape[0]
    for k in range(n - 1):
        piv = a[k, k]
        hi = min(n, k + bw + 1)
        for i in range(k + 1, hi):
            if a[i, k] != 0.0:
                l = a[i, k] / piv
                a[i, k] = l
                for j in range(k + 1, hi):
                    a[i, j] -= l * a[k, j]


@nb.njit(cache=True)
def band_solve(lu: np.ndarray, bw: int, b: np.ndarray, x: np.ndarray) -> None:
    n = lu.shape[0]
    for i in range(n):
        s = b[i]
        for j in range(max(0, i - bw), i):
            s -= lu[i, j] * x[j]
        x[i] = s
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, min(n, i + bw + 1)):
            s -= lu[i, j] * x[j]
        x[i] = s / lu[i, i]


@nb.njit(cache=True)
def band_matvec(a: np.ndarray, bw: int, x: np.ndarray, y: np.ndarray) -> None:
    n = a.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(max(0, i - bw), min(n, i + bw + 1)):
            s += a[i, j] * x[j]
        y[i] = s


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


@nb.njit(cache=True)
def amb_force(x: float, i: float, km: float, c: float, i0: float) -> tuple[float, float, float]:
    """Force of one axis and its partial derivatives in x and i."""
    ip = i0 + i
    im = i0 - i
    gm = c - x
    gp = c + x
    f = km * (ip * ip / (gm * gm) - im * im / (gp * gp))
    dfdx = 2.0 * km * (ip * ip / (gm * gm * gm) + im * im / (gp * gp * gp))
    dfdi = 2.0 * km * (ip / (gm * gm) + im / (gp * gp))
    return f, dfdx, dfdi


@nb.njit(cache=True)
def _forces(
    y: np.ndarray,
    ydot: np.ndarray,
    n_ax: int,
    n_tdb: int,
    u0: np.ndarray,
    ug: np.ndarray,
    ibase: np.ndarray,
    act_b: float,
    lam_guess: np.ndarray,
    par: np.ndarray,
    f_out: np.ndarray,
    jac: np.ndarray,
    lam_out: np.ndarray,
    cur_out: np.ndarray,
    usat_out: np.ndarray,
    fn_out: np.ndarray,
) -> None:
    """Nonlinear forces at the end of the step and their Jacobian ``dF/dy``.

    ``y`` holds the AMB axis displacements, then rotor (x, y) at each TDB,
    then TDB (x, y); ``f_out`` the AMB axis forces, then contact (Fx, Fy) on
    the rotor at each TDB. ``fn_out`` receives the normal part of the contact
    force (for the energy split).
    """
    km, cm, i0 = par[P_KM], par[P_CM], par[P_I0]
    for r in range(jac.shape[0]):
        for c in range(jac.shape[1]):
            jac[r, c] = 0.0
    for k in range(n_ax):
        x = y[k]
        u = u0[k] + ug[k] * x
        if u > i0:
            us = i0
            dus = 0.0
        elif u < -i0:
            us = -i0
            dus = 0.0
        else:
            us = u
            dus = ug[k]
        i = ibase[k] + act_b * us
        f, dfdx, dfdi = amb_force(x, i, km, cm, i0)
        f_out[k] = f
        jac[k, k] = dfdx + dfdi * act_b * dus
        cur_out[k] = i
        usat_out[k] = us
    ct, mu, rj, vreg = par[P_CT], par[P_MU], par[P_RJ], par[P_VREG]
    ha, hb, om = par[P_HA], par[P_HB], par[P_OMEGA]
    for j in range(n_tdb):
        ir = n_ax + 2 * j
        it = n_ax + 2 * n_tdb + 2 * j
        dx = y[ir] - y[it]
        dy = y[ir + 1] - y[it + 1]
        r = math.sqrt(dx * dx + dy * dy)
        col = n_ax + 2 * j
        s = r - ct
        if s <= 0.0 or r == 0.0:
            f_out[col] = 0.0
            f_out[col + 1] = 0.0
            fn_out[2 * j] = 0.0
            fn_out[2 * j + 1] = 0.0
            lam_out[j] = 0.0
            continue
        lam = invert(s, ha, hb, lam_guess[j])
        lam_out[j] = lam
        nx = dx / r
        ny = dy / r
        tx = -ny
        ty = nx
        vt = (ydot[ir] - ydot[it]) * tx + (ydot[ir + 1] - ydot[it + 1]) * ty
        sig = math.tanh((om * rj + vt) / vreg)
        f_out[col] = -lam * (nx + mu * sig * tx)
        f_out[col + 1] = -lam * (ny + mu * sig * ty)
        fn_out[2 * j] = -lam * nx
        fn_out[2 * j + 1] = -lam * ny
        # dlam/ds = 1/h'(lam); d n/d delta = (I - n n^T)/r; t = rot90(n)
        dls = 1.0 / compliance_slope(lam, ha, hb)
        # derivative of F = -lam (n + mu sig t) w.r.t. delta (2x2)
        p00 = (1.0 - nx * nx) / r
        p01 = -nx * ny / r
        p11 = (1.0 - ny * ny) / r
        # dn/ddelta = P ; dt/ddelta = R P with R = [[0,-1],[1,0]]
        dt00 = -p01
        dt01 = -p11
        dt10 = p00
        dt11 = p01
        gx = nx + mu * sig * tx
        gy = ny + mu * sig * ty
        d00 = -(dls * gx * nx + lam * (p00 + mu * sig * dt00))
        d01 = -(dls * gx * ny + lam * (p01 + mu * sig * dt01))
        d10 = -(dls * gy * nx + lam * (p01 + mu * sig * dt10))
        d11 = -(dls * gy * ny + lam * (p11 + mu * sig * dt11))
        jac[col, ir] += d00
        jac[col, ir + 1] += d01
        jac[col + 1, ir] += d10
        jac[col + 1, ir + 1] += d11
        jac[col, it] -= d00
        jac[col, it + 1] -= d01
        jac[col + 1, it] -= d10
        jac[col + 1, it + 1] -= d11


@nb.njit(cache=True)
def run_steps(
    n_steps: int,
    h: float,
    t0: float,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    mass: np.ndarray,
    damp: np.ndarray,
    circ: np.ndarray,
    lu: np.ndarray,
    bw: int,
    zmat: np.ndarray,
    ymat: np.ndarray,
    f_grav: np.ndarray,
    exo_dofs: np.ndarray,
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
    out_rows: np.ndarray,
    rec: np.ndarray,
    rec_every: int,
    rec_start: int,
    acc: np.ndarray,
    newton_tol: float,
    stats: np.ndarray,
) -> tuple[int, int, int]:
    """Advance ``n_steps``; returns ``(status, steps done, records written)``.

    Arrays ``q, v, a, ctrl_z, cur, usat, piston, demand, f_nl, lam`` hold the
    state and are updated in place. ``exo``, ``u_add``, ``p_ext`` and
    ``follow`` are tabulated at ``n_steps + 1`` instants (start included).
    """
    n = q.shape[0]
    n_ax = cur.shape[0]
    n_tdb = lam.shape[0]
    m = f_nl.shape[0]
    ny = ymat.shape[0]
    nc = ctrl_phi.shape[0]
    a0 = 4.0 / (h * h)
    a1 = 2.0 / h
    a2 = 4.0 / h
    rhs = np.empty(n)
    tmp = np.empty(n)
    tmp2 = np.empty(n)
    qs = np.empty(n)
    qn = np.empty(n)
    vn = np.empty(n)
    y_old = ymat @ q
    yd_old = ymat @ v
    w = ymat @ zmat
    ys = np.empty(ny)
    y = np.empty(ny)
    yd = np.empty(ny)
    fnew = f_nl.copy()
    fres = np.empty(m)
    jac_y = np.zeros((m, ny))
    jac = np.empty((m, m))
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
    for k in range(n_steps):
        t1 = t0 + (k + 1) * h
        # --- TDB pistons: follow law on the rotor position at the step start
        for j in range(n_tdb):
            ir = n_ax + 2 * j
            gx = follow[k + 1, j] * y_old[ir] + p_ext[k + 1, 2 * j]
            gy = follow[k + 1, j] * y_old[ir + 1] + p_ext[k + 1, 2 * j + 1]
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
        # --- linear predictor
        for i in range(n):
            tmp[i] = a0 * q[i] + a2 * v[i] + a[i]
            tmp2[i] = a1 * q[i] + v[i]
        band_matvec(mass, bw, tmp, rhs)
        band_matvec(damp, bw, tmp2, qn)
        for i in range(n):
            rhs[i] += qn[i] + f_grav[i]
        for e in range(exo_dofs.shape[0]):
            rhs[exo_dofs[e]] += exo[k + 1, e]
        for j in range(n_tdb):
            rhs[tdb_dofs[2 * j]] += fat_new[2 * j]
            rhs[tdb_dofs[2 * j + 1]] += fat_new[2 * j + 1]
        band_solve(lu, bw, rhs, qs)
        for r in range(ny):
            s = 0.0
            for i in range(n):
                s += ymat[r, i] * qs[i]
            ys[r] = s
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
        # --- Newton on the nonlinear forces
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
            _forces(y, yd, n_ax, n_tdb, u0, ug, ibase, act_b, lam, par,
                    fres, jac_y, lam_new, cur_new, usat_new, fn_new)
            err = 0.0
            scale = 1.0
            for c in range(m):
                fres[c] = fnew[c] - fres[c]
                err = max(err, abs(fres[c]))
                scale = max(scale, abs(fnew[c]))
            if err <= newton_tol * scale:
                converged = True
                break
            for r in range(m):
                for c in range(m):
                    s = 0.0
                    for l in range(ny):
                        s += jac_y[r, l] * w[l, c]
                    jac[r, c] = (1.0 if r == c else 0.0) - s
            if not small_solve(jac, fres):
                break
            for c in range(m):
                fnew[c] -= fres[c]
        stats[0] += it_count
        if it_count > stats[1]:
            stats[1] = it_count
        if not converged:
            return NEWTON_FAILED, k, n_rec
        # --- commit the step
        for i in range(n):
            s = qs[i]
            for c in range(m):
                s += zmat[i, c] * fnew[c]
            qn[i] = s
        finite = True
        for i in range(n):
            vn[i] = a1 * (qn[i] - q[i]) - v[i]
            anew = a0 * (qn[i] - q[i]) - a2 * v[i] - a[i]
            if not (math.isfinite(qn[i]) and math.isfinite(anew)):
                finite = False
            tmp[i] = qn[i] - q[i]
            tmp2[i] = 0.5 * (vn[i] + v[i])
            a[i] = anew
        if not finite:
            return NONFINITE, k, n_rec
        # --- work terms, trapezoidal averages (exact energy identity of Newmark)
        for e in range(exo_dofs.shape[0]):
            dw = 0.5 * (exo[k, e] + exo[k + 1, e]) * tmp[exo_dofs[e]]
            if exo_group[e] == 0:
                acc[E_UNB] += dw
            else:
                acc[E_DIST] += dw
        s = 0.0
        for i in range(n):
            s += f_grav[i] * tmp[i]
        acc[E_GRAV] += s
        for kx in range(n_ax):
            acc[E_AMB] += 0.5 * (f_nl[kx] + fnew[kx]) * (y[kx] - y_old[kx])
        for j in range(n_tdb):
            ir = n_ax + 2 * j
            it = n_ax + 2 * n_tdb + 2 * j
            for d in range(2):
                dd = (y[ir + d] - y_old[ir + d]) - (y[it + d] - y_old[it + d])
                ftot = 0.5 * (f_nl[n_ax + 2 * j + d] + fnew[n_ax + 2 * j + d])
                fnor = 0.5 * (fn_old[2 * j + d] + fn_new[2 * j + d])
                acc[E_NORMAL] += fnor * dd
                acc[E_FRIC] += (ftot - fnor) * dd
                acc[E_PISTON] += 0.5 * (fat_old[2 * j + d] + fat_new[2 * j + d]) * (y[it + d] - y_old[it + d])
        band_matvec(damp, bw, tmp2, rhs)
        s = 0.0
        for i in range(n):
            s += tmp2[i] * rhs[i]
        acc[E_DISS] += h * s
        for i in range(n):
            tmp2[i] = 0.5 * (qn[i] + q[i])
        band_matvec(circ, bw, tmp2, rhs)
        s = 0.0
        for i in range(n):
            s -= tmp[i] * rhs[i]
        acc[E_CIRC] += s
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
            f_nl[c] = fnew[c]
        for j in range(n_tdb):
            lam[j] = lam_new[j]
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
        if (rec_start + k + 1) % rec_every == 0 and n_rec < rec.shape[0]:
            row = rec[n_rec]
            row[0] = t1
            col = 1
            for r in range(ny):
                row[col] = y[r]
                col += 1
            for j in range(n_tdb):
                row[col] = lam[j]
                col += 1
            for c in range(m):
                row[col] = f_nl[c]
                col += 1
            for kx in range(n_ax):
                row[col] = cur[kx]
                col += 1
                row[col] = u0[kx] + ug[kx] * y[kx]
                col += 1
            for i in range(2 * n_tdb):
                row[col] = piston[i]
                col += 1
                row[col] = demand[i]
                col += 1
                row[col] = fat_old[i]
                col += 1
            for r in range(out_rows.shape[0]):
                s = 0.0
                for i in range(n):
                    s += out_rows[r, i] * q[i]
                row[col] = s
                col += 1
            row[col] = it_count
            n_rec += 1
    return OK, n_steps, n_rec


@nb.njit(cache=True)
def hertz_energy(lam: np.ndarray, a: float, b: float) -> float:
    s = 0.0
    for j in range(lam.shape[0]):
        s += energy(lam[j], a, b)
    return s
