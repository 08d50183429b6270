"""Stability of an orbit from its Floquet multipliers.

The model is linearised about the orbit: the rotor and rings (on a Ritz
basis, below), the controller states and the currents, with the AMB force
law, the saturation and the contact (normal stiffness, friction) at their
tangents. The monodromy matrix is the product over ``samples`` intervals of
the revolution of fourth-order Magnus steps (the exponential of the system
at the interval's two Gauss points and their commutator); the orbit is asymptotically stable when every multiplier lies
inside the unit circle.

The mechanical part is projected on the modes below ``cutoff_rad_s`` of the
rotor and rings with the AMBs at their design stiffness, with and without
the contact at its tangent stiffness on the orbit, and on the static
deflections under unit AMB and contact forces: the stiff contact then keeps
its quasi-static compliance, which a modal truncation alone would lose.

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> from relev.model.orbits.balance import OrbitProblem
>>> rig, _, sm = load_models()
>>> orbit = OrbitProblem(sm, harmonics=3).solve(1000.0, 5e-3)
>>> st = floquet(orbit, samples=32)
>>> st["stable"], st["max_multiplier"] < 1.0
(True, True)
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg as sl

from relev.model.amb import linearisation
from relev.model.contact import compliance_slope
from relev.model.controller import actuator_rate_rad_s
from relev.model.orbits.balance import Orbit
from relev.model.orbits.harmonics import FourierBasis

CUTOFF_RAD_S = 2.0e5
"""Ritz modes kept below this frequency (the contact's own modes lie near 3e4 rad/s)."""
STABILITY_MARGIN = 1e-6
"""A multiplier within this of the unit circle is reported as neutral, not stable."""


def ritz_basis(orbit: Orbit, cutoff_rad_s: float = CUTOFF_RAD_S) -> np.ndarray:
    """``(n, r)`` mass-orthonormal basis of the rotor and ring coordinates (see module docstring)."""
    sm = orbit.problem.sm
    na = sm.n_axes
    _ki, kx = linearisation(sm.rig.amb)
    sax, bc = sm.ymat[:na], sm.bnl[:, na:]
    k_amb = 2.0 * kx
    k0 = sm.stiffness + k_amb * sax.T @ sax
    f = orbit.contact_force_N(64)
    law = orbit.problem.laws(orbit.speed_rad_s)
    f_ref = max(float(f.max()), 100.0)
    k_c = 1.0 / compliance_slope(f_ref, law.params[9], law.params[10])
    vecs = []
    for k_ref in (k0, k0 + k_c * bc @ bc.T):
        w2, phi = sl.eigh(k_ref, sm.mass)
        vecs.append(phi[:, w2 < cutoff_rad_s**2])
        vecs.append(np.linalg.solve(k_ref, np.hstack([sax.T, bc])))
    v = np.hstack(vecs)
    # mass-orthonormalise, dropping directions the set repeats
    mr = v.T @ sm.mass @ v
    lam, u = np.linalg.eigh(mr)
    keep = lam > 1e-10 * lam.max()
    return v @ (u[:, keep] / np.sqrt(lam[keep]))


def floquet(orbit: Orbit, samples: int | None = None, cutoff_rad_s: float = CUTOFF_RAD_S) -> dict[str, Any]:
    """Floquet multipliers of ``orbit`` (see module docstring).

    Parameters
    ----------
    orbit
        A converged orbit.
    samples
        Piecewise-constant intervals per revolution (default: the orbit problem's AFT samples).
    cutoff_rad_s
        Ritz modes kept below this frequency.

    Returns
    -------
    dict
        ``max_multiplier`` (modulus), ``stable``, ``multipliers`` (the six of
        largest modulus, as ``[real, imag]``), ``kind`` of the critical one
        (``fold`` for a real multiplier above +1, ``flip`` below -1,
        ``torus`` for a complex pair: quasi-periodic motion), the frequency
        a departure oscillates at, modulo the running speed
        (``departure_frequency_rad_s``: half the speed for a flip), and ``n_states``.
    """
    pb = orbit.problem
    sm = pb.sm
    na, _nt = sm.n_axes, sm.n_tdb
    ch = pb.channels
    basis = FourierBasis(pb.basis.harmonics, samples or pb.basis.samples)
    t_mat = ritz_basis(orbit, cutoff_rad_s)
    r = t_mat.shape[1]
    speed = orbit.speed_rad_s
    mr_inv = np.linalg.inv(t_mat.T @ sm.mass @ t_mat)
    cr = t_mat.T @ sm.damping(speed) @ t_mat
    kr = t_mat.T @ sm.stiffness_at(speed) @ t_mat
    sx = sm.ymat[:na] @ t_mat
    sc = sm.bnl[:, na:].T @ t_mat
    ac, bcc, cc, dc = sm.ctrl
    nc = ac.shape[0]
    ki, kx = linearisation(sm.rig.amb)
    wa = actuator_rate_rad_s(sm.rig.amb)
    n_x = 2 * r + na * nc + na
    iz, ii = 2 * r, 2 * r + na * nc
    a0 = np.zeros((n_x, n_x))
    a0[:r, r : 2 * r] = np.eye(r)
    a0[r : 2 * r, :r] = -mr_inv @ kr
    a0[r : 2 * r, r : 2 * r] = -mr_inv @ cr
    for k in range(na):
        rows = slice(iz + k * nc, iz + (k + 1) * nc)
        a0[rows, rows] = ac
        a0[rows, :r] = bcc @ sx[k : k + 1]
    a0[ii:, ii:] = -wa * np.eye(na)

    # Fourth-order Magnus steps: the system at the two Gauss points of each
    # interval, with their commutator.
    period = 2 * np.pi / speed
    h = period / basis.samples
    gauss = np.array([0.5 - np.sqrt(3) / 6, 0.5 + np.sqrt(3) / 6])
    theta = 2 * np.pi * ((np.arange(basis.samples)[:, None] + gauss[None, :]) / basis.samples).ravel()
    z = basis.evaluate(orbit.coef, theta)
    zdot = speed * basis.evaluate(orbit.coef @ basis.angular.T, theta)
    _, jz, jv = pb.laws(speed).evaluate(z, zdot)

    def system(m: int) -> np.ndarray:
        a = a0.copy()
        dfdx = kx + np.diag(jz[m][na : 2 * na, ch.x])
        dfdi = ki + np.diag(jz[m][na : 2 * na, ch.i])
        dsat = 1.0 + np.diag(jz[m][:na, ch.u])
        jc = jz[m][2 * na :, ch.gap]
        jcv = jv[m][2 * na :, ch.gap]
        # forces on the rotor: AMB axes through Sax^T, contacts through Bc
        a[r : 2 * r, :r] += mr_inv @ (sx.T @ (dfdx[:, None] * sx) + sc.T @ jc @ sc)
        a[r : 2 * r, r : 2 * r] += mr_inv @ (sc.T @ jcv @ sc)
        a[r : 2 * r, ii:] += mr_inv @ (sx.T * dfdi[None, :])
        for k in range(na):
            cols = slice(iz + k * nc, iz + (k + 1) * nc)
            a[ii + k, cols] = wa * dsat[k] * cc[0]
            a[ii + k, :r] += wa * dsat[k] * dc[0, 0] * sx[k]
        return a

    phi = np.eye(n_x)
    for m in range(basis.samples):
        a1, a2 = system(2 * m), system(2 * m + 1)
        omega = 0.5 * h * (a1 + a2) + (np.sqrt(3) / 12) * h**2 * (a2 @ a1 - a1 @ a2)
        phi = sl.expm(omega) @ phi
    mult = np.linalg.eigvals(phi)
    order = np.argsort(-np.abs(mult))
    mult = mult[order]
    top = mult[0]
    kind = "torus" if abs(top.imag) > 1e-09 * abs(top) else "fold" if top.real > 0 else "flip"
    mmax = float(abs(top))
    return {
        "max_multiplier": mmax,
        "stable": mmax < 1.0 - STABILITY_MARGIN,
        "kind": kind,
        # the critical multiplier's angle: the frequency (modulo the running
        # speed) that a departure from the orbit oscillates at
        "departure_frequency_rad_s": float(abs(np.angle(top))) / (2 * np.pi) * speed,
        "multipliers": [[float(m.real), float(m.imag)] for m in mult[:6]],
        "n_states": n_x,
        "samples": basis.samples,
    }
