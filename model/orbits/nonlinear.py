"""The nonlinear inputs of an orbit, sampled over one revolution, and their Jacobians.

With the channels and inputs of :mod:`relev.model.orbits.linear`, each sample
gives ``w1 = sat(u) - u``, ``w2 = f(x, i) - kx x - ki i`` and the contact
force of each TDB (Hertz line contact, regularised Coulomb friction), the
same laws and parameters as the simulator's kernel
(:mod:`relev.model.simulation.kernel`).

Examples
--------
>>> import numpy as np
>>> from relev.model.simulation.assembly import load_models
>>> rig, _, sm = load_models()
>>> law = NonlinearLaws.for_model(sm, 1000.0)
>>> z = np.zeros((16, 4)); z[12] = 0.5e-3   # rotor 0.5 mm off centre in x at TDB-A
>>> w, jz, jv = law.evaluate(z, np.zeros_like(z))
>>> bool(w[8, 0] < -500.0), jz.shape
(True, (4, 12, 16))
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from relev.model.amb import linearisation
from relev.model.contact import HertzLaw, compliance_slope, invert
from relev.model.simulation.assembly import SimModel
from relev.model.simulation.nonlinear_forces import amb_force

FRICTION_REGULARISATION_M_S = 1e-3
"""The simulator's default (:attr:`relev.model.simulation.options.SimOptions.friction_regularisation_m_s`)."""


@dataclass(frozen=True)
class NonlinearLaws:
    """Parameters of the AMB and contact laws at one speed (SI)."""

    n_axes: int
    n_tdb: int
    params: np.ndarray

    @classmethod
    def for_model(
        cls,
        sm: SimModel,
        speed_rad_s: float,
        contact_form: str = "standard",
        friction_regularisation_m_s: float = FRICTION_REGULARISATION_M_S,
    ) -> NonlinearLaws:
        rig = sm.rig
        amb, tdb = rig.amb, rig.tdb
        ki, kx = linearisation(amb)
        law = HertzLaw.for_rig(rig, contact_form)
        p = np.array(
            [
                amb.force_coefficient_n_m2_a2,
                amb.clearance_m,
                amb.bias_current_a,
                kx,
                ki,
                tdb.clearance_m,
                tdb.friction_coefficient,
                tdb.radius_m - tdb.clearance_m,
                friction_regularisation_m_s,
                law.a,
                law.b,
                speed_rad_s,
                1.0,
            ]
        )
        return cls(sm.n_axes, sm.n_tdb, p)

    def softened(self, factor: float) -> NonlinearLaws:
        """These laws with the contact's penetration scaled by ``factor`` (1: the
        physical law; smaller: softer, the homotopy that finds a rub orbit; 0:
        no contact)."""
        p = self.params.copy()
        p[12] = factor
        return NonlinearLaws(self.n_axes, self.n_tdb, p)

    def evaluate(self, z: np.ndarray, zdot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Inputs ``w`` (``n_w x N``) at samples of the channels ``z`` and their
        time derivatives ``zdot`` (``n_z x N``, per s), with ``dw/dz`` and
        ``dw/dzdot`` (``N x n_w x n_z``)."""
        n = z.shape[1]
        nw = 2 * self.n_axes + 2 * self.n_tdb
        w = np.zeros((nw, n))
        jz = np.zeros((n, nw, z.shape[0]))
        jv = np.zeros((n, nw, z.shape[0]))
        _evaluate(np.ascontiguousarray(z), np.ascontiguousarray(zdot), self.n_axes, self.n_tdb, self.params, w, jz, jv)
        return w, jz, jv

    def contact_forces(self, z: np.ndarray) -> np.ndarray:
        """Normal contact force (N) at each TDB, ``(n_tdb, N)``."""
        out = np.zeros((self.n_tdb, z.shape[1]))
        g0 = 3 * self.n_axes
        for j in range(self.n_tdb):
            r = np.hypot(z[g0 + 2 * j], z[g0 + 2 * j + 1])
            s = r - self.params[5]
            for m in np.nonzero(s > 0)[0]:
                out[j, m] = invert(float(s[m]) * self.params[12], self.params[9], self.params[10], 0.0)
        return out


@nb.njit(cache=True)
def _evaluate(z, zd, na, nt, p, w, jz, jv):
    km, cm, i0, kx, ki = p[0], p[1], p[2], p[3], p[4]
    ct, mu, rj, vreg, ha, hb, om, soft = p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12]
    n = z.shape[1]
    for m in range(n):
        for k in range(na):
            u = z[na + k, m]
            if u > i0:
                w[k, m] = i0 - u
                jz[m, k, na + k] = -1.0
            elif u < -i0:
                w[k, m] = -i0 - u
                jz[m, k, na + k] = -1.0
            x = z[k, m]
            i = z[2 * na + k, m]
            f, dfdx, dfdi = amb_force(x, i, km, cm, i0)
            w[na + k, m] = f - kx * x - ki * i
            jz[m, na + k, k] = dfdx - kx
            jz[m, na + k, 2 * na + k] = dfdi - ki
        for j in range(nt):
            ig = 3 * na + 2 * j
            iw = 2 * na + 2 * j
            dx = z[ig, m]
            dy = z[ig + 1, m]
            r = math.sqrt(dx * dx + dy * dy)
            s = r - ct
            if s <= 0.0 or r == 0.0 or soft == 0.0:
                continue
            lam = invert(soft * s, ha, hb, 0.0)
            nx = dx / r
            ny = dy / r
            tx = -ny
            ty = nx
            vx = zd[ig, m]
            vy = zd[ig + 1, m]
            vt = vx * tx + vy * ty
            sig = math.tanh((om * rj + vt) / vreg)
            dsig = (1.0 - sig * sig) / vreg
            w[iw, m] = -lam * (nx + mu * sig * tx)
            w[iw + 1, m] = -lam * (ny + mu * sig * ty)
            dls = soft / compliance_slope(lam, ha, hb)
            p00 = (1.0 - nx * nx) / r
            p01 = -nx * ny / r
            p11 = (1.0 - ny * ny) / r
            # t = R n with R a quarter turn: dt/d(delta) = R P
            dt00 = -p01
            dt01 = -p11
            dt10 = p00
            dt11 = p01
            # d vt / d(delta) = v . dt/d(delta)
            gv0 = vx * dt00 + vy * dt10
            gv1 = vx * dt01 + vy * dt11
            gx = nx + mu * sig * tx
            gy = ny + mu * sig * ty
            jz[m, iw, ig] = -(dls * gx * nx + lam * (p00 + mu * sig * dt00) + lam * mu * tx * dsig * gv0)
            jz[m, iw, ig + 1] = -(dls * gx * ny + lam * (p01 + mu * sig * dt01) + lam * mu * tx * dsig * gv1)
            jz[m, iw + 1, ig] = -(dls * gy * nx + lam * (p01 + mu * sig * dt10) + lam * mu * ty * dsig * gv0)
            jz[m, iw + 1, ig + 1] = -(dls * gy * ny + lam * (p11 + mu * sig * dt11) + lam * mu * ty * dsig * gv1)
            jv[m, iw, ig] = -lam * mu * dsig * tx * tx
            jv[m, iw, ig + 1] = -lam * mu * dsig * tx * ty
            jv[m, iw + 1, ig] = -lam * mu * dsig * ty * tx
            jv[m, iw + 1, ig + 1] = -lam * mu * dsig * ty * ty
