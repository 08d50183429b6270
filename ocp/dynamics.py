"""The recovery OCP's model: reduced rotor, AMB loop, TDBs, pistons, unbalance.

Everything linear at constant speed is one LTI system ``x' = A x + B w``:

* the reduced rotor (modes below the cutoff plus static corrections at the
  AMB and TDB stations, :mod:`relev.model.reduction`) with gyroscopic,
  internal-damping and circulatory terms at the case speed;
* the AMBs linearised at the centre (``ki i + kx x``), the designed
  controller on every axis and the current lag, whose input (the total current
  command) is saturated at the bias current;
* the TDB moving masses on ``k_te, c_te`` whose base is the piston end, and the
  800 Hz piston lags;
* a two-state oscillator ``[cos theta, sin theta]`` that generates the
  unbalance forces exactly.

The nonlinear parts enter through ``w``: the saturated current command
(feedback plus the OCP's additive current), the piston demands, the contact
forces at the TDBs, and the difference between the AMB force law (eq. 7) and
its linearisation, evaluated at the actual displacement and current; and a
constant channel for the weight of the rotor and of the TDB masses. The
plant's AMB integrators hold the rotor up against its weight, so without it
a state taken from the simulator rises (72 um at the AMBs within 20 ms
of the 22 g free orbit). The
saturation matters: in a persistent rub the AMB next to the rubbing TDB is
driven far into it, and without it the model loses the rub by itself. ``w`` is taken piecewise linear between the
shooting nodes, and the linear part is discretised exactly for that (first-
order hold), so that ``x_{k+1} = Phi x_k + G0 w_k + G1 w_{k+1}`` with no
integration error in the linear dynamics.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> rig = load_rig()
>>> om = build_ocp_model(rig, build_rotor(rig), 1170.0, {"disk1": 0.02})
>>> om.n_x == 2 * om.n_rotor + 8 + 24 + 4 + 2
True
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg as sla

from relev.model.amb import axis_vectors, linearisation
from relev.model.contact import HertzLaw
from relev.model.controller import INTEGRAL_STATE, actuator_rate_rad_s, controller_ss
from relev.model.linear_system import amb_axis_maps
from relev.model.reduction import ReducedRotor, bearing_stations, reduce_rotor
from relev.model.rig import Rig
from relev.model.rotor import GRAVITY_M_S2, RotorModel, gravity_load
from relev.model.trajectory import amb_axes
from relev.model.unbalance import Unbalance

# layout of the input vector w; the last channel is the constant 1 that carries the weights
W_CURRENT, W_DEMAND, W_CONTACT, W_AMB_NL, W_GRAVITY = 0, 4, 8, 12, 16
N_W = 17
SATURATION_ROUNDING_A = 0.02
FAST_MODE_RAD_S = float("inf")


def first_order_hold(
    a: np.ndarray, b: np.ndarray, step_s: float, fraction: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi, G0, G1)`` of ``x' = a x + b w`` over ``fraction * step_s``, with
    ``w`` ramping linearly from ``w_k`` to ``w_{k+1}`` over the whole ``step_s``:
    ``x(fraction * step_s) = Phi x_k + G0 w_k + G1 w_{k+1}`` (exact)."""
    n, m = b.shape
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n] = a * step_s
    big[:n, n : n + m] = b * step_s
    big[n : n + m, n + m :] = np.eye(m)
    e = sla.expm(big * fraction)
    ga, gb = e[:n, n : n + m], e[:n, n + m :]
    return e[:n, :n], ga - gb, gb


@dataclass
class OcpModel:
    """Linear part, its maps and the data of the nonlinear terms."""

    rig: Rig
    reduced: ReducedRotor
    speed_rad_s: float
    A: np.ndarray
    B: np.ndarray
    n_rotor: int
    n_ctrl: int
    # index ranges in x
    i_q: slice
    i_v: slice
    i_tdb: slice
    i_tdbv: slice
    i_ctrl: slice
    i_cur: slice
    i_piston: slice
    i_osc: slice
    # output maps (rows act on x)
    amb_axis: np.ndarray  # (4, n_x) axis displacements at the AMBs
    tdb_rotor: np.ndarray  # (4, n_x) rotor (x, y) at each TDB
    tdb_mass: np.ndarray  # (4, n_x) TDB (x, y)
    command: np.ndarray  # (4, n_x) feedback current command per axis
    ki: float
    kx: float
    law: HertzLaw
    axis_tdb: np.ndarray

    @property
    def n_x(self) -> int:
        return self.A.shape[0]

    def discretise(self, step_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact first-order-hold discretisation ``(Phi, G0, G1)`` for ``step_s``."""
        return first_order_hold(self.A, self.B, step_s)

    @property
    def tdb_names(self) -> list[str]:
        """The rig's TDBs, in the order of the contact forces."""
        return [s.name for s in self.rig.tdb.stations]

    @property
    def axis_names(self) -> list[str]:
        """The AMB control axes (``A+45``, ...), in the order of the currents."""
        return amb_axes(self.rig)

    @property
    def integral_current(self) -> np.ndarray:
        """``(4, n_x)``: the integral action's part of each axis's feedback
        current command (A). The integral is the loop's slowest state: wound
        up in a rub, it moves the orbit's centre for tens of revolutions after
        the rub ends. The integral columns of :attr:`command`."""
        axes = np.arange(self.command.shape[0])
        cols = self.i_ctrl.start + axes * self.n_ctrl + INTEGRAL_STATE
        out = np.zeros_like(self.command)
        out[axes, cols] = self.command[axes, cols]
        return out

    @property
    def tdb_relative_velocity(self) -> np.ndarray:
        """``(4, n_x)``: velocity of the rotor relative to the TDB mass, (x, y) at each TDB."""
        out = np.zeros((4, self.n_x))
        out[:, self.i_v] = self.tdb_rotor[:, self.i_q]
        out[:, self.i_tdbv] = -self.tdb_mass[:, self.i_tdb]
        return out

    def approach_speed(self, y: ca.SX, x_dot_rel: ca.SX, r: ca.SX) -> ca.SX:
        """Radial speed (m/s) of the rotor towards each TDB ring, from the
        outputs ``y``, the relative velocities ``tdb_relative_velocity @ x``
        and the relative radii ``r`` (:meth:`relative_radius` of ``y``)."""
        rel = y[12:16] - y[16:20]
        return ca.vertcat(*[(rel[2 * j] * x_dot_rel[2 * j] + rel[2 * j + 1] * x_dot_rel[2 * j + 1]) / r[j] for j in range(2)])

    def osc_state(self, theta_rad: float) -> np.ndarray:
        return np.array([np.cos(theta_rad), np.sin(theta_rad)])

    @property
    def output_map(self) -> np.ndarray:
        """``(20, n_x)``: AMB axis displacements, currents, feedback commands,
        rotor (x, y) at each TDB and TDB (x, y) — all the nonlinear terms need."""
        cur = np.zeros((4, self.n_x))
        cur[:, self.i_cur] = np.eye(4)
        return np.vstack([self.amb_axis, cur, self.command, self.tdb_rotor, self.tdb_mass])

    def modal_discretisation(
        self, step_s: float, fast_rad_s: float | None = None, fraction: float = 1.0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The FOH transition in real modal coordinates, fast modes made quasi-static.

        With ``A V = V A~`` (``A~`` block diagonal, 1x1 and 2x2 blocks), the modes
        faster than ``fast_rad_s`` follow the inputs quasi-statically,
        ``xi_f = -A~_ff^-1 B~_f w`` (singular perturbation); the slow modes keep
        the exact first-order-hold transition ``xi_s+ = Phi xi_s + G0 w + G1 w+``.
        The default keeps every mode: making the rotor's static-correction modes
        and the TDB mass quasi-static turns the contact into a stiff algebraic
        spring that the NLP solvers handle badly, and taking out only the
        controller's filter poles led IPOPT to a different local optimum whose
        replay fell into the mirror rub (``docs/solver.md``).

        ``fraction`` < 1 gives the state at ``fraction * step_s`` into an
        interval whose inputs still ramp over the whole ``step_s`` (the
        instants between the nodes where the OCP checks the clearance).

        Returns ``(V_s, Phi, G0, G1, W_s, D)`` with ``x = V_s xi_s + D w`` and
        ``xi_s = W_s x`` (the slow rows of ``V^-1``); ``Phi`` is block diagonal.
        """
        v, vinv, at, bt, slow = self._modal_basis(fast_rad_s if fast_rad_s is not None else FAST_MODE_RAD_S)
        a_ss = at[np.ix_(slow, slow)]
        b_s = bt[slow]
        a_ff = at[np.ix_(~slow, ~slow)]
        d = -v[:, ~slow] @ np.linalg.solve(a_ff, bt[~slow]) if (~slow).any() else np.zeros((self.n_x, N_W))
        phi, g0, g1 = first_order_hold(a_ss, b_s, step_s, fraction)
        phi[np.abs(phi) < 1e-11 * np.abs(phi).max()] = 0.0
        return v[:, slow], phi, g0, g1, vinv[slow], d

    def _modal_basis(self, fast: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(V, V^-1, A~, B~, slow)``: real modal basis of ``A``, normalised columns."""
        lam, vec = np.linalg.eig(self.A)
        cols, mags = [], []
        used = np.zeros(len(lam), dtype=bool)
        for i in np.argsort(np.abs(lam)):
            if used[i]:
                continue
            used[i] = True
            if abs(lam[i].imag) > 1e-9 * max(1.0, abs(lam[i])):
                j = int(np.argmin(np.abs(lam - np.conj(lam[i])) + used * 1e300))
                used[j] = True
                vv = vec[:, i] if lam[i].imag > 0 else vec[:, j]
                cols += [vv.real, vv.imag]
                mags += [abs(lam[i])] * 2
            else:
                cols.append(vec[:, i].real)
                mags.append(abs(lam[i]))
        v = np.column_stack(cols)
        v /= np.linalg.norm(v, axis=0)
        vinv = np.linalg.inv(v)
        return v, vinv, vinv @ self.A @ v, vinv @ self.B, np.array(mags) <= fast

    def nonlinear_function(self) -> ca.Function:
        """:meth:`nonlinear_inputs` as a function ``w(y, lambda, u)`` of numbers or symbols."""
        ys = ca.SX.sym("y", self.output_map.shape[0])
        ls = ca.SX.sym("lam", 2)
        us = ca.SX.sym("u", 8)
        return ca.Function("w", [ys, ls, us], [self.nonlinear_inputs(ys, ls, us)])

    def nonlinear_inputs(self, y: ca.SX, lam: ca.SX, controls: ca.SX) -> ca.SX:
        """``w(y, lambda, u)`` from the outputs ``y = output_map @ x`` (see module docstring).

        ``controls`` is ``[AMB currents (4), piston demands per axis (4)]``;
        ``lam`` the normal contact force at each TDB (N).
        """
        rig = self.rig
        km, c, i0 = rig.amb.force_coefficient_n_m2_a2, rig.amb.clearance_m, rig.amb.bias_current_a
        disp, cur, cmd = y[0:4], y[4:8], y[8:12]
        u = cmd + controls[0:4]
        e = SATURATION_ROUNDING_A
        # clip to +-i0 with corners rounded over e: smooth for the NLP, within e of the hard clip
        u_sat = 0.5 * (ca.sqrt((u + i0) ** 2 + e**2) - ca.sqrt((u - i0) ** 2 + e**2))
        f = km * ((i0 + cur) ** 2 / (c - disp) ** 2 - (i0 - cur) ** 2 / (c + disp) ** 2)
        df = f - (self.ki * cur + self.kx * disp)
        mu = rig.tdb.friction_coefficient
        fc = []
        for j in range(2):
            dx = y[12 + 2 * j] - y[16 + 2 * j]
            dy = y[13 + 2 * j] - y[17 + 2 * j]
            r = ca.sqrt(dx**2 + dy**2 + 1e-18)
            nx, ny = dx / r, dy / r
            # friction opposes the slip of the spinning journal: along -t, t = rot90(n)
            fc += [-lam[j] * (nx - mu * ny), -lam[j] * (ny + mu * nx)]
        return ca.vertcat(u_sat, controls[4:8], ca.vertcat(*fc), df, 1.0)

    def relative_radius(self, y: ca.SX) -> ca.SX:
        return ca.vertcat(
            *[ca.sqrt((y[12 + 2 * j] - y[16 + 2 * j]) ** 2 + (y[13 + 2 * j] - y[17 + 2 * j]) ** 2 + 1e-18) for j in range(2)]
        )

    def gap(self, y: ca.SX, lam: ca.SX) -> ca.SX:
        """``c_t + h(lambda) - delta_r`` at each TDB (m), the complementarity partner of lambda.

        ``h`` is smoothed at zero force (``sqrt(lambda^2 + 1 N^2)`` in the
        logarithm) so that it is differentiable there and defined for the
        negative iterates of a solver; the change is below 0.1 nm at 1 N.
        """
        a, b = self.law.a, self.law.b
        r = self.relative_radius(y)
        h = a * lam * (2.0 / 3.0 + ca.log(b / ca.sqrt(lam**2 + 1.0)))
        return self.rig.tdb.clearance_m + h - r

    def amb_force(self, y: ca.SX) -> ca.SX:
        rig = self.rig
        km, c, i0 = rig.amb.force_coefficient_n_m2_a2, rig.amb.clearance_m, rig.amb.bias_current_a
        disp, cur = y[0:4], y[4:8]
        return km * ((i0 + cur) ** 2 / (c - disp) ** 2 - (i0 - cur) ** 2 / (c + disp) ** 2)


def build_ocp_model(
    rig: Rig,
    rotor: RotorModel,
    speed_rad_s: float,
    unbalance_kg: dict[str, float],
    cutoff_rad_s: float = 3000.0,
    contact_form: str = "standard",
    phases_deg: dict[str, float] | None = None,
) -> OcpModel:
    """Assemble the OCP's linear system at ``speed_rad_s`` (see module docstring)."""
    red = reduce_rotor(rotor, rig, cutoff_rad_s, stations=bearing_stations(rig))
    nr = red.n_dof
    ki, kx = linearisation(rig.amb)
    s_axes = amb_axis_maps(red, rig)
    na = s_axes.shape[0]
    ac, bc, cc, dc = controller_ss(rig.controller)
    nc = ac.shape[0]
    wa = actuator_rate_rad_s(rig.amb)
    tp = rig.tdb
    wp = 2 * np.pi * tp.actuator_bandwidth_hz
    w = speed_rad_s
    i_q = slice(0, nr)
    i_v = slice(nr, 2 * nr)
    i_tdb = slice(2 * nr, 2 * nr + 4)
    i_tdbv = slice(2 * nr + 4, 2 * nr + 8)
    i_ctrl = slice(2 * nr + 8, 2 * nr + 8 + na * nc)
    i_cur = slice(i_ctrl.stop, i_ctrl.stop + na)
    i_piston = slice(i_cur.stop, i_cur.stop + 4)
    i_osc = slice(i_piston.stop, i_piston.stop + 2)
    n = i_osc.stop
    A = np.zeros((n, n))
    B = np.zeros((n, N_W))
    minv = np.linalg.inv(red.M)
    k_rotor = red.K + w * red.circulatory() - kx * s_axes.T @ s_axes
    c_rotor = red.C + w * red.G
    A[i_q, i_v] = np.eye(nr)
    A[i_v, i_q] = -minv @ k_rotor
    A[i_v, i_v] = -minv @ c_rotor
    A[i_v, i_cur] = minv @ (ki * s_axes.T)
    B[i_v, W_AMB_NL : W_AMB_NL + 4] = minv @ s_axes.T
    B[i_v, W_GRAVITY] = minv @ gravity_load(red)
    tdb_maps = [red.translation_map(f"tdb_{s.name}") for s in tp.stations]
    for j, bm in enumerate(tdb_maps):
        B[i_v, W_CONTACT + 2 * j : W_CONTACT + 2 * j + 2] = minv @ bm.T
    # TDB masses: m xt'' = -k (xt - p) - c (xt' - p') - F_contact, p' = wp (pd - p)
    e = axis_vectors(rig.amb)
    to_xy = np.zeros((4, 4))
    for j in range(2):
        for k in range(2):
            to_xy[2 * j : 2 * j + 2, 2 * j + k] = e[k]
    m_t, k_t, c_t = tp.moving_mass_kg, tp.support_stiffness_n_m, tp.support_damping_n_s_m
    A[i_tdb, i_tdbv] = np.eye(4)
    A[i_tdbv, i_tdb] = -k_t / m_t * np.eye(4)
    A[i_tdbv, i_tdbv] = -c_t / m_t * np.eye(4)
    A[i_tdbv, i_piston] = (k_t - c_t * wp) / m_t * to_xy
    B[i_tdbv, W_DEMAND : W_DEMAND + 4] = c_t * wp / m_t * to_xy
    B[i_tdbv, W_CONTACT : W_CONTACT + 4] = -np.eye(4) / m_t
    B[i_tdbv.start + 1 : i_tdbv.stop : 2, W_GRAVITY] = -GRAVITY_M_S2
    # pistons per axis
    A[i_piston, i_piston] = -wp * np.eye(4)
    B[i_piston, W_DEMAND : W_DEMAND + 4] = wp * np.eye(4)
    # controller per axis and the current lag: i' = wa (sat(u_fb + u_add) - i)
    command = np.zeros((na, n))
    for k in range(na):
        rows = slice(i_ctrl.start + k * nc, i_ctrl.start + (k + 1) * nc)
        A[rows, rows] = ac
        A[rows, i_q] += bc @ s_axes[k : k + 1]
        command[k, rows] = cc[0]
        command[k, i_q] += dc[0, 0] * s_axes[k]
    A[i_cur, i_cur] = -wa * np.eye(na)
    B[i_cur, W_CURRENT : W_CURRENT + 4] = wa * np.eye(na)
    # unbalance oscillator z = [cos theta, sin theta], z' = w [-sin, cos]
    A[i_osc, i_osc] = np.array([[0.0, -w], [w, 0.0]])
    ub = Unbalance.on_disks(rig, unbalance_kg, phases_deg)
    bx, by = ub.distribution(red)
    me = np.array(ub.masses_kg) * ub.radius_m * w**2
    ph = np.array(ub.phases_rad)
    # fx = me (cos th cos ph - sin th sin ph), fy = me (sin th cos ph + cos th sin ph)
    fz = bx @ np.column_stack([me * np.cos(ph), -me * np.sin(ph)]) + by @ np.column_stack([me * np.sin(ph), me * np.cos(ph)])
    A[i_v, i_osc] = minv @ fz
    amb_axis = np.zeros((na, n))
    amb_axis[:, i_q] = s_axes
    tdb_rotor = np.zeros((4, n))
    tdb_mass = np.zeros((4, n))
    for j, bm in enumerate(tdb_maps):
        tdb_rotor[2 * j : 2 * j + 2, i_q] = bm
        tdb_mass[2 * j : 2 * j + 2, i_tdb.start + 2 * j : i_tdb.start + 2 * j + 2] = np.eye(2)
    return OcpModel(
        rig,
        red,
        w,
        A,
        B,
        nr,
        nc,
        i_q,
        i_v,
        i_tdb,
        i_tdbv,
        i_ctrl,
        i_cur,
        i_piston,
        i_osc,
        amb_axis,
        tdb_rotor,
        tdb_mass,
        command,
        ki,
        kx,
        HertzLaw.for_rig(rig, contact_form),
        e,
    )


def state_from_simulation(om: OcpModel, sim_state: object, n_full_rotor: int, theta_rad: float) -> np.ndarray:
    """Project a high-fidelity state (full FE) onto the OCP's coordinates.

    The rotor part uses the mass-orthonormality of the reduced basis,
    ``p = T' M q``; the controller, current, TDB and piston states carry over.
    """
    st = sim_state
    red = om.reduced
    x = np.zeros(om.n_x)
    q = np.asarray(st.q)  # type: ignore[attr-defined]
    v = np.asarray(st.v)  # type: ignore[attr-defined]
    x[om.i_q] = red.project(q[:n_full_rotor])
    x[om.i_v] = red.project(v[:n_full_rotor])
    x[om.i_tdb] = q[n_full_rotor : n_full_rotor + 4]
    x[om.i_tdbv] = v[n_full_rotor : n_full_rotor + 4]
    x[om.i_ctrl] = np.asarray(st.ctrl_z).ravel()  # type: ignore[attr-defined]
    x[om.i_cur] = np.asarray(st.cur)  # type: ignore[attr-defined]
    p_xy = np.asarray(st.piston)  # type: ignore[attr-defined]
    e = om.axis_tdb
    x[om.i_piston] = np.concatenate([e @ p_xy[2 * j : 2 * j + 2] for j in range(2)])
    x[om.i_osc] = om.osc_state(theta_rad)
    return x
