"""The simulator's model split into a linear part and a few nonlinear channels, per harmonic.

The linear part is the rotor with its TDB rings, the controller and the
actuator lag, closed through the AMBs linearised at the centre
(``f = kx x + ki i``). What the linearisation leaves out enters as three
groups of nonlinear inputs ``w``:

``w1``
    current saturation, ``sat(u) - u`` on each axis (A);
``w2``
    the AMB force law's remainder, ``f(x, i) - kx x - ki i`` (N);
``w3``
    the contact force (Fx, Fy) on the rotor at each TDB (N).

The channels ``z`` the nonlinearities read are, per axis, the displacement
``x`` (m), the current command ``u`` (A) and the current ``i`` (A), then the
rotor-minus-ring displacement (x, y) at each TDB (m). Harmonic ``k`` of a
periodic solution satisfies ``Z_k = G_k W_k + E_k`` (:class:`HarmonicSystem`).

At ``k = 0`` the controller's integral action makes ``G`` infinite: a
periodic solution instead has zero mean sensor displacement, and the mean
current command is whatever holds the rotor there. The mean is solved that
way (a bordered static solve), not through ``G_0``.

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> from relev.model.unbalance import Unbalance
>>> rig, _, sm = load_models()
>>> ub = Unbalance.on_disks(rig, {"disk2": 1.0})
>>> hs = HarmonicSystem.build(sm, 1000.0, 3, ub)
>>> hs.gain.shape, hs.n_z, hs.n_w
((4, 16, 12), 16, 12)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from relev.model.amb import linearisation
from relev.model.controller import INTEGRAL_STATE, actuator_rate_rad_s
from relev.model.simulation.assembly import SimModel
from relev.model.unbalance import Unbalance

DISPLACEMENT_SCALE_M = 1e-4
"""Displacement channels are solved in units of 0.1 mm, currents in A."""


@dataclass(frozen=True)
class Channels:
    """Index ranges of the channels ``z`` and the nonlinear inputs ``w``."""

    n_axes: int
    n_tdb: int

    @property
    def x(self) -> slice:
        return slice(0, self.n_axes)

    @property
    def u(self) -> slice:
        return slice(self.n_axes, 2 * self.n_axes)

    @property
    def i(self) -> slice:
        return slice(2 * self.n_axes, 3 * self.n_axes)

    @property
    def gap(self) -> slice:
        return slice(3 * self.n_axes, 3 * self.n_axes + 2 * self.n_tdb)

    @property
    def n_z(self) -> int:
        return 3 * self.n_axes + 2 * self.n_tdb

    @property
    def n_w(self) -> int:
        return 2 * self.n_axes + 2 * self.n_tdb

    def scale(self) -> np.ndarray:
        """Units of the solved channels: displacements in 0.1 mm, currents in A."""
        s = np.ones(self.n_z)
        s[self.x] = DISPLACEMENT_SCALE_M
        s[self.gap] = DISPLACEMENT_SCALE_M
        return s


@dataclass(frozen=True)
class HarmonicSystem:
    """Per harmonic ``k = 0..H``: ``gain[k]`` (``n_z x n_w``) and the responses to the
    unbalance (``unbalance[k]``, per unit of its masses) and to gravity (``gravity[k]``).

    ``mech_*`` keep the rotor-and-ring coordinates (``n`` per harmonic) behind
    each, from which the whole mechanical state of an orbit follows.
    """

    sm: SimModel
    speed_rad_s: float
    harmonics: int
    channels: Channels
    gain: np.ndarray
    unbalance: np.ndarray
    gravity: np.ndarray
    mech_gain: np.ndarray
    mech_unbalance: np.ndarray
    mech_gravity: np.ndarray

    @property
    def n_z(self) -> int:
        return self.channels.n_z

    @property
    def n_w(self) -> int:
        return self.channels.n_w

    @classmethod
    def build(
        cls, sm: SimModel, speed_rad_s: float, harmonics: int, unbalance: Unbalance, gravity: bool = True
    ) -> HarmonicSystem:
        """The linear part at ``speed_rad_s`` (rad/s) for harmonics ``0..harmonics``.

        Parameters
        ----------
        sm
            The simulator's model (:func:`relev.model.simulation.assembly.build_sim_model`).
        speed_rad_s
            Constant rotor speed, rad/s.
        harmonics
            Highest harmonic of the running speed kept.
        unbalance
            The unbalance whose masses the orbit problems scale.
        gravity
            Include the weight of the rotor and the rings.
        """
        ch = Channels(sm.n_axes, sm.n_tdb)
        n, na, nt = sm.n, sm.n_axes, sm.n_tdb
        na + 2 * nt
        amb = sm.rig.amb
        ki, kx = linearisation(amb)
        wa = actuator_rate_rad_s(amb)
        sax = sm.ymat[:na]
        bc = sm.bnl[:, na:]
        b_in = sm.bnl
        f_unb = np.zeros(n, dtype=complex)
        f_unb[: sm.n_rotor] = unbalance.phasor(sm.rotor, speed_rad_s)
        f_grav = sm.f_grav if gravity else np.zeros(n)
        ac, bcc, cc, dc = sm.ctrl
        m, c, k_mat = sm.mass, sm.damping(speed_rad_s), sm.stiffness_at(speed_rad_s)

        gain = np.zeros((harmonics + 1, ch.n_z, ch.n_w), dtype=complex)
        e_unb = np.zeros((harmonics + 1, ch.n_z), dtype=complex)
        e_grav = np.zeros((harmonics + 1, ch.n_z), dtype=complex)
        mech = np.zeros((harmonics + 1, n, ch.n_w), dtype=complex)
        m_unb = np.zeros((harmonics + 1, n), dtype=complex)
        m_grav = np.zeros((harmonics + 1, n), dtype=complex)

        # k = 0: K q - ki Sax^T u0 = Sax^T (ki w1 + w2) + Bc w3 + F, Sax q = 0
        big = np.zeros((n + na, n + na))
        big[:n, :n] = k_mat
        big[:n, n:] = -ki * sax.T
        big[n:, :n] = sax
        rhs = np.zeros((n + na, ch.n_w + 1))
        rhs[:n, : ch.n_w] = b_in @ _input_map(na, nt, ki)
        rhs[:n, -1] = f_grav
        sol = np.linalg.solve(big, rhs)
        mech[0] = sol[:n, : ch.n_w]
        m_grav[0] = sol[:n, -1]
        for col, dest in ((slice(0, ch.n_w), gain[0]), (slice(ch.n_w, ch.n_w + 1), None)):
            blk = sol[:, col]
            out = np.zeros((ch.n_z, blk.shape[1]))
            out[ch.gap] = bc.T @ blk[:n]
            out[ch.u] = blk[n:]
            out[ch.i] = blk[n:]
            if dest is None:
                e_grav[0] = out[:, 0]
            else:
                out[ch.i, :na] += np.eye(na)
                dest[:] = out

        eye_c = np.eye(ac.shape[0])
        for h in range(1, harmonics + 1):
            s = 1j * h * speed_rad_s
            kc = (cc @ np.linalg.solve(s * eye_c - ac, bcc) + dc)[0, 0]
            act = wa / (s + wa)
            h_amb = kx + ki * act * kc
            dyn = s * s * m + s * c + k_mat - h_amb * (sax.T @ sax)
            rhs_c = np.column_stack([b_in @ _input_map(na, nt, ki * act), f_unb if h == 1 else np.zeros(n)])
            q = np.linalg.solve(dyn, rhs_c)
            mech[h] = q[:, : ch.n_w]
            m_unb[h] = q[:, -1]
            for blk, dest in ((q[:, : ch.n_w], gain[h]), (q[:, -1:], None)):
                out = np.zeros((ch.n_z, blk.shape[1]), dtype=complex)
                out[ch.x] = sax @ blk
                out[ch.gap] = bc.T @ blk
                out[ch.u] = kc * out[ch.x]
                out[ch.i] = act * out[ch.u]
                if dest is None:
                    e_unb[h] = out[:, 0]
                else:
                    out[ch.i, :na] += act * np.eye(na)
                    dest[:] = out
        return cls(sm, float(speed_rad_s), harmonics, ch, gain, e_unb, e_grav, mech, m_unb, m_grav)

    def controller_states(self, x_harmonics: np.ndarray, u0: np.ndarray) -> np.ndarray:
        """Complex controller-state amplitudes ``(H + 1, n_axes, n_c)`` from the axis
        displacement harmonics ``(H + 1, n_axes)`` and the mean current commands."""
        ac, bcc, cc, _ = self.sm.ctrl
        nc = ac.shape[0]
        out = np.zeros((self.harmonics + 1, self.channels.n_axes, nc), dtype=complex)
        # at k = 0 only the integrator holds a value: the sensor displacement's mean is zero
        out[0, :, INTEGRAL_STATE] = np.asarray(u0) / cc[0, INTEGRAL_STATE]
        for h in range(1, self.harmonics + 1):
            res = np.linalg.solve(1j * h * self.speed_rad_s * np.eye(nc) - ac, bcc)[:, 0]
            out[h] = x_harmonics[h][:, None] * res[None, :]
        return out


def _input_map(na: int, nt: int, w1_gain: complex) -> np.ndarray:
    """``(na + 2 nt, n_w)``: the mechanical inputs (axis forces, contact forces) per nonlinear input."""
    out = np.zeros((na + 2 * nt, 2 * na + 2 * nt), dtype=complex if isinstance(w1_gain, complex) else float)
    out[:na, :na] = w1_gain * np.eye(na)
    out[:na, na : 2 * na] = np.eye(na)
    out[na:, 2 * na :] = np.eye(2 * nt)
    return out
