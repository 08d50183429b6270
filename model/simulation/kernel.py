"""Compiled time-stepping core of the high-fidelity simulator.

Average-acceleration Newmark (trapezoidal) on the mechanical system, whose
linear part ``S = 4M/h^2 + 2C/h + K`` is factored once per speed chunk
(block-tridiagonal LU of the FE node blocks, or a stored inverse for small
dense reduced models). Every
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

from relev.model.contact import compliance_slope, energy, invert

# layout of the parameter vector ``par``
P_KM, P_CM, P_I0, P_CT, P_MU, P_RJ, P_VREG, P_HA, P_HB = range(9)
P_KTE, P_CTE, P_STROKE, P_FBLOCK, P_WP, P_OMEGA, P_AMB_LIMIT, P_ENERGY, P_GUARD = range(9, 18)
N_PAR = 18

# energy accumulator slots
E_UNB, E_DIST, E_GRAV, E_AMB, E_PISTON, E_FRIC, E_NORMAL, E_DISS, E_CIRC = range(9)
N_ENERGY = 9

# per-TDB slots of ``stats``: time in contact, last and first contact time,
# peak force, peak force of the first contact episode, that episode's state
# (0 before it, 1 in it, 2 after it)
N_TDB_STATS = 6

# status codes
OK, NEWTON_FAILED, NONFINITE, AMB_GAP_EXCEEDED, NEAR_CONTACT = 0, 1, 2, 3, 4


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


@nb.njit(cache=True)
def near_contact(y: np.ndarray, yd: np.ndarray, lam: np.ndarray, n_ax: int, clearance: float, guard: float, h: float) -> bool:
    """Whether a TDB is in contact, or its gap is below ``guard`` plus four
    steps ``h`` of the rotor's approach speed towards the ring.

    ``y`` and ``yd`` are the output map's values and rates: the axis
    displacements, then the rotor and the ring positions at each TDB.
    """
    n_tdb = lam.shape[0]
    for j in range(n_tdb):
        if lam[j] > 0.0:
            return True
        ir = n_ax + 2 * j
        it = n_ax + 2 * n_tdb + 2 * j
        dx = y[ir] - y[it]
        dy = y[ir + 1] - y[it + 1]
        r = math.sqrt(dx * dx + dy * dy)
        vr = ((yd[ir] - yd[it]) * dx + (yd[ir + 1] - yd[it + 1]) * dy) / max(r, 1e-300)
        if clearance - r < guard + 4.0 * h * max(vr, 0.0):
            return True
    return False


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

    Only the non-zero entries of ``jac`` are written: ``(k, k)`` for an AMB
    axis and the 2x4 block of each TDB contact.

    ``y`` holds the AMB axis displacements, then rotor (x, y) at each TDB,
    then TDB (x, y); ``f_out`` the AMB axis forces, then contact (Fx, Fy) on
    the rotor at each TDB. ``fn_out`` receives the normal part of the contact
    force (for the energy split).
    """
    km, cm, i0 = par[P_KM], par[P_CM], par[P_I0]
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
        for rr in range(2):
            jac[col + rr, ir] = 0.0
            jac[col + rr, ir + 1] = 0.0
            jac[col + rr, it] = 0.0
            jac[col + rr, it + 1] = 0.0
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
        jac[col, ir] = d00
        jac[col, ir + 1] = d01
        jac[col + 1, ir] = d10
        jac[col + 1, ir + 1] = d11
        jac[col, it] = -d00
        jac[col, it + 1] = -d01
        jac[col + 1, it] = -d10
        jac[col + 1, it + 1] = -d11


@nb.njit(cache=True)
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
    state and are updated in place. ``stats`` accumulates Newton iterations
    (total, max) and, per TDB (:data:`N_TDB_STATS` slots),
    time in contact, last and first contact time, peak contact force and the
    peak of the first contact episode, resolved at every step. With
    ``par[P_GUARD] > 0`` the run stops with ``NEAR_CONTACT`` after the first
    step that ends :func:`near_contact`. ``exo``, ``u_add``, ``p_ext`` and
    ``follow`` are tabulated at ``n_steps + 1`` instants (start included).
    ``dia`` holds mass, damping and circulatory matrices in diagonal storage;
    ``blk_*`` are the block factors of ``S`` (empty to use ``sinv`` instead);
    ``zt`` is ``(S^-1 B)'``; ``y_idx, y_val`` and ``e_idx, e_val`` are the
    sparse rows of the output map and the columns of the exogenous force
    distribution (index -1 pads).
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
    do_energy = par[P_ENERGY] != 0.0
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
    guard = par[P_GUARD]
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
            s = 0.0
            for l in range(y_idx.shape[1]):
                i = y_idx[r, l]
                if i < 0:
                    break
                s += y_val[r, l] * qs[i]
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
            _forces(y, yd, n_ax, n_tdb, u0, ug, ibase, act_b, lam, par, fres, jac_y, lam_new, cur_new, usat_new, fn_new)
            err = 0.0
            scale = 1.0
            for c in range(m):
                fres[c] = fnew[c] - fres[c]
                err = max(err, abs(fres[c]))
                scale = max(scale, abs(fnew[c]))
            if err <= newton_tol * scale:
                converged = True
                break
            # dF/dy is sparse: an AMB force depends on its own axis only, a
            # contact force on the rotor and TDB positions at that TDB.
            for r in range(n_ax):
                d = jac_y[r, r]
                for c in range(m):
                    jac[r, c] = (1.0 if r == c else 0.0) - d * w[r, c]
            for j in range(n_tdb):
                ir = n_ax + 2 * j
                it = n_ax + 2 * n_tdb + 2 * j
                for rr in range(2):
                    r = n_ax + 2 * j + rr
                    for c in range(m):
                        s = (
                            jac_y[r, ir] * w[ir, c]
                            + jac_y[r, ir + 1] * w[ir + 1, c]
                            + jac_y[r, it] * w[it, c]
                            + jac_y[r, it + 1] * w[it + 1, c]
                        )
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
            qn[i] = qs[i]
        for c in range(m):
            fc = fnew[c]
            if fc != 0.0:
                for i in range(n):
                    qn[i] += zt[c, i] * fc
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
        for e in range(n_exo):
            g = 0.5 * (exo[k, e] + exo[k + 1, e])
            if g == 0.0:
                continue
            s = 0.0
            for l in range(e_idx.shape[1]):
                i = e_idx[e, l]
                if i < 0:
                    break
                s += e_val[e, l] * tmp[i]
            dw = g * s
            if exo_group[e] == 0:
                acc[E_UNB] += dw
            else:
                acc[E_DIST] += dw
        if do_energy:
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
        if do_energy:
            acc[E_DISS] += h * dia_quad(damp, tmp2, tmp2, bw)
            for i in range(n):
                tmp2[i] = 0.5 * (qn[i] + q[i])
            acc[E_CIRC] -= dia_quad(circ, tmp2, tmp, bw)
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
                row[col] = u_add[k + 1, kx]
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
        if guard > 0.0 and near_contact(y, yd, lam, n_ax, par[P_CT], guard, h):
            return NEAR_CONTACT, k + 1, n_rec
    return OK, n_steps, n_rec


@nb.njit(cache=True)
def hertz_energy(lam: np.ndarray, a: float, b: float) -> float:
    s = 0.0
    for j in range(lam.shape[0]):
        s += energy(lam[j], a, b)
    return s
