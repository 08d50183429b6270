"""The simulator's nonlinear forces at the end of a step, and their Jacobian.

The AMB force law on each control axis, with the command saturated at the
bias current, and the Hertz contact with regularised friction at each TDB
(:func:`nonlinear_forces`), found by the kernel's Newton iteration
(:mod:`relev.model.simulation.kernel`); :func:`hertz_energy` is the
contacts' stored energy for the energy audit.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from relev.model.contact import compliance_slope, energy, invert
from relev.model.simulation.kernel_layout import P_CM, P_CT, P_HA, P_HB, P_I0, P_KM, P_MU, P_OMEGA, P_RJ, P_VREG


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
def nonlinear_forces(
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
def hertz_energy(lam: np.ndarray, a: float, b: float) -> float:
    s = 0.0
    for j in range(lam.shape[0]):
        s += energy(lam[j], a, b)
    return s
