"""Running a high-fidelity simulation: initial state, chunks, checks, records.

The run advances in chunks (``SimOptions.chunk_s``). Between chunks the
runner tabulates the exogenous inputs, refactors the linear part when the
speed has moved by more than ``speed_tolerance_rad_s`` (the gyroscopic and
circulatory terms use the speed of the chunk; the unbalance uses the exact
``Omega(t)`` and ``Omega'(t)``), reports progress and stops on a failed
Newton solve, a non-finite state, or a rotor outside the AMB gap. A stopped
run keeps everything computed so far and is marked partial. With a free step
(``SimOptions.free_step_s``) the chunks clear of contact take the longer
step and end where a TDB gap closes in; the chunks in and near contact take
``step_s``.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> from relev.model.unbalance import Unbalance
>>> from relev.model.simulation.assembly import build_sim_model
>>> from relev.model.simulation.inputs import SimSetup, SpeedProfile
>>> rig = load_rig()
>>> sm = build_sim_model(rig, build_rotor(rig))
>>> setup = SimSetup(0.002, SpeedProfile.constant(900.0), Unbalance.on_disks(rig, {"disk2": 1e-3}))
>>> res = simulate(sm, setup, SimOptions(progress=False))
>>> res.status, res.partial
('complete', False)
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from relev.model.amb import axis_force
from relev.model.contact import HertzLaw
from relev.model.linear_system import controlled_system
from relev.model.progress import Progress
from relev.model.simulation import kernel as K
from relev.model.simulation import kernel_layout as KL
from relev.model.simulation.assembly import SimModel, discrete_controller
from relev.model.simulation.banded import block_factor
from relev.model.simulation.energy import energy_audit, stored_energy
from relev.model.simulation.feedback import FeedbackLoop, Layout
from relev.model.simulation.inputs import SimSetup
from relev.model.simulation.nonlinear_forces import hertz_energy
from relev.model.simulation.options import SimOptions
from relev.model.simulation.result import SimResult, build_channels


@dataclass
class SimState:
    """Complete state of the simulated system at one instant."""

    t_s: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    ctrl_z: np.ndarray
    cur: np.ndarray
    usat: np.ndarray
    piston: np.ndarray
    demand: np.ndarray
    f_nl: np.ndarray
    lam: np.ndarray

    def copy(self) -> SimState:
        return SimState(
            self.t_s,
            *(np.array(getattr(self, f)) for f in ("q", "v", "a", "ctrl_z", "cur", "usat", "piston", "demand", "f_nl", "lam")),
        )


@dataclass
class _Factor:
    speed: float
    bw: int
    blocks: tuple[np.ndarray, np.ndarray, np.ndarray]
    sinv: np.ndarray
    zt: np.ndarray
    dia: np.ndarray


def to_dia(a: np.ndarray, bw: int) -> np.ndarray:
    """Diagonal storage ``d[k, i] = a[i, i + k - bw]`` of a banded matrix."""
    n = a.shape[0]
    d = np.zeros((2 * bw + 1, n))
    for k in range(2 * bw + 1):
        off = k - bw
        i = np.arange(max(0, -off), min(n, n - off))
        d[k, i] = a[i, i + off]
    return d


def sparse_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``a`` as padded (index, value) arrays; index -1 pads."""
    nnz = [np.nonzero(r)[0] for r in a]
    width = max([len(x) for x in nnz] + [1])
    idx = -np.ones((a.shape[0], width), dtype=np.int64)
    val = np.zeros((a.shape[0], width))
    for r, cols in enumerate(nnz):
        idx[r, : len(cols)] = cols
        val[r, : len(cols)] = a[r, cols]
    return idx, val


def _factor(sm: SimModel, speed: float, h: float) -> _Factor:
    s = sm.newmark_matrix(speed, h)
    bw = sm.bandwidth(speed, h)
    zt = np.ascontiguousarray(np.linalg.solve(s, sm.bnl).T)
    dia = np.stack([to_dia(sm.mass, bw), to_dia(sm.damping(speed), bw), to_dia(speed * sm.circulatory, bw)])
    if bw <= 7 and s.shape[0] % 4 == 0:
        blocks = block_factor(s)
        sinv = np.zeros((1, 1))
    else:
        blocks = (np.zeros((0, 4, 4)),) * 3
        sinv = np.ascontiguousarray(np.linalg.inv(s))
    return _Factor(speed, bw, blocks, sinv, zt, dia)


def _par(sm: SimModel, law: HertzLaw, opt: SimOptions, speed: float) -> np.ndarray:
    rig = sm.rig
    p = np.zeros(KL.N_PAR)
    p[KL.P_KM] = rig.amb.force_coefficient_n_m2_a2
    p[KL.P_CM] = rig.amb.clearance_m
    p[KL.P_I0] = rig.amb.bias_current_a
    p[KL.P_CT] = rig.tdb.clearance_m
    p[KL.P_MU] = rig.tdb.friction_coefficient
    p[KL.P_RJ] = rig.tdb.radius_m - rig.tdb.clearance_m
    p[KL.P_VREG] = opt.friction_regularisation_m_s
    p[KL.P_HA] = law.a
    p[KL.P_HB] = law.b
    p[KL.P_KTE] = rig.tdb.support_stiffness_n_m
    p[KL.P_CTE] = rig.tdb.support_damping_n_s_m
    p[KL.P_STROKE] = rig.tdb.stroke_radial_m
    p[KL.P_FBLOCK] = rig.tdb.blocking_force_n
    p[KL.P_WP] = 2 * np.pi * rig.tdb.actuator_bandwidth_hz
    p[KL.P_OMEGA] = speed
    p[KL.P_AMB_LIMIT] = opt.amb_gap_fraction * rig.amb.clearance_m
    p[KL.P_ENERGY] = 1.0 if opt.energy_audit else 0.0
    return p


def initial_state(sm: SimModel, setup: SimSetup, law: HertzLaw | None = None) -> SimState:
    """Steady contact-free orbit of the linearised loop at the start speed.

    The synchronous response to the unbalance and the static deflection under
    gravity are solved on the assembled linear closed loop (same controller
    states as the kernel); the nonlinear forces are then evaluated at that
    state and the accelerations made consistent with them, so the run starts
    on (close to) its orbit with no artificial transient.
    """
    rig = sm.rig
    t0 = setup.start_s
    speed0 = float(setup.speed.speed(np.array([t0]))[0])
    theta0 = float(setup.speed.angle(np.array([t0]))[0])
    cl = controlled_system(sm.rotor, rig)
    a = cl.A(speed0)
    x = np.zeros(cl.n_states)
    if speed0 > 0:
        f = setup.unbalance.phasor(sm.rotor, speed0)
        xc = np.linalg.solve(1j * speed0 * np.eye(cl.n_states) - a, cl.B_force @ f)
        x += np.real(xc * np.exp(1j * theta0))
    if setup.gravity:
        x += np.linalg.solve(a, -cl.B_force @ sm.f_grav_rotor)
    nr, na, nt = sm.n_rotor, sm.n_axes, sm.n_tdb
    nc = sm.ctrl[0].shape[0]
    q = np.zeros(sm.n)
    v = np.zeros(sm.n)
    q[:nr] = x[:nr]
    v[:nr] = x[nr : 2 * nr]
    if setup.gravity:
        q[sm.tdb_dofs[1::2]] = sm.f_grav[sm.tdb_dofs[1::2]] / rig.tdb.support_stiffness_n_m
    cur = x[2 * nr : 2 * nr + na].copy()
    ctrl_z = x[2 * nr + na :].reshape(na, nc).copy()
    y = sm.ymat @ q
    cc, dc = sm.ctrl[2][0], sm.ctrl[3][0, 0]
    i0 = rig.amb.bias_current_a
    usat = np.clip(ctrl_z @ cc + dc * y[:na], -i0, i0)
    f_nl = np.zeros(na + 2 * nt)
    f_nl[:na] = axis_force(rig.amb, y[:na], cur)
    lam = np.zeros(nt)
    law = law or HertzLaw.for_rig(rig)
    for j in range(nt):
        d = y[na + 2 * j : na + 2 * j + 2] - y[na + 2 * nt + 2 * j : na + 2 * nt + 2 * j + 2]
        r = float(np.hypot(*d))
        if r > rig.tdb.clearance_m:
            lam[j] = law.force(r - rig.tdb.clearance_m)
            f_nl[na + 2 * j : na + 2 * j + 2] = -lam[j] * d / r
    state = SimState(t0, q, v, np.zeros(sm.n), ctrl_z, cur, usat, np.zeros(2 * nt), np.zeros(2 * nt), f_nl, lam)
    state.a = _consistent_acceleration(sm, setup, state, speed0, theta0)
    return state


def _consistent_acceleration(sm: SimModel, setup: SimSetup, st: SimState, speed: float, theta: float) -> np.ndarray:
    exo, dist = _exo_tables(sm, setup, np.array([st.t_s]), np.array([theta]), np.array([speed]))
    f = sm.f_grav * (1.0 if setup.gravity else 0.0) + dist @ exo[0] + sm.bnl @ st.f_nl
    kte, cte = sm.rig.tdb.support_stiffness_n_m, sm.rig.tdb.support_damping_n_s_m
    wp = 2 * np.pi * sm.rig.tdb.actuator_bandwidth_hz
    f[sm.tdb_dofs] += kte * st.piston + cte * wp * (st.demand - st.piston)
    rhs = f - sm.damping(speed) @ st.v - sm.stiffness_at(speed) @ st.q
    return np.linalg.solve(sm.mass, rhs)


def _exo_tables(
    sm: SimModel, setup: SimSetup, t: np.ndarray, theta: np.ndarray, speed: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Unbalance and disturbance forces on the step grid, and their distribution."""
    ub = setup.unbalance
    bx, by = ub.distribution(sm.rotor)
    acc = setup.speed.acceleration(t)
    cols = []
    dist_cols = []
    me = np.array(ub.masses_kg) * ub.radius_m
    for k in range(len(ub.disks)):
        ang = theta + ub.phases_rad[k]
        cols.append(me[k] * (speed**2 * np.cos(ang) + acc * np.sin(ang)))
        cols.append(me[k] * (speed**2 * np.sin(ang) - acc * np.cos(ang)))
        dist_cols.append(bx[:, k])
        dist_cols.append(by[:, k])
    for d in setup.disturbances:
        fx, fy = d.force_xy(t, theta)
        b = sm.rotor.translation_map(d.station)
        cols += [fx, fy]
        dist_cols += [b[0], b[1]]
    n_exo = len(cols)
    table = np.column_stack(cols) if cols else np.zeros((len(t), 0))
    dist = np.zeros((sm.n, n_exo))
    if n_exo:
        dist[: sm.n_rotor] = np.column_stack(dist_cols)
    return table, dist


def _input_tables(sm: SimModel, setup: SimSetup, t: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, ...]:
    u_add = np.zeros((len(t), sm.n_axes))
    p_axis = np.zeros((len(t), 2 * sm.n_tdb))
    for src in setup.inputs:
        u = src.amb_current_a(t, theta)
        if u is not None:
            u_add += u
        p = src.tdb_demand_m(t, theta)
        if p is not None:
            p_axis += p
    # per-axis piston demands to (x, y): p = sum_k p_k e_k
    p_ext = np.zeros_like(p_axis)
    e = sm.axis_tdb
    for j in range(sm.n_tdb):
        for k in range(2):
            p_ext[:, 2 * j : 2 * j + 2] += p_axis[:, 2 * j + k, None] * e[k][None, :]
    follow = np.zeros((len(t), sm.n_tdb))
    names = sm.tdb_names
    for f in setup.follow:
        follow[:, names.index(f.tdb)] += f.gain_at(t)
    return u_add, p_ext, follow


def simulate(
    sm: SimModel,
    setup: SimSetup,
    options: SimOptions | None = None,
    state: SimState | None = None,
    metadata: dict | None = None,
    snapshot_times_s: np.ndarray | list[float] | None = None,
) -> SimResult:
    """Run ``setup`` on the model ``sm``; see the module docstring.

    Parameters
    ----------
    sm
        The model (:func:`relev.model.simulation.assembly.build_sim_model`).
    setup
        Duration (s), speed profile (rad/s), unbalance, gravity,
        disturbances and input tables.
    options
        Step (s), sampling, tolerances (default :class:`SimOptions`).
    state
        Continue from a previous run's final state; by default the run starts
        on the steady linear orbit (:func:`initial_state`).
    metadata
        Kept in the result and in every file it exports.
    snapshot_times_s
        Times (s, rounded to the step grid) at which a copy of the complete
        state is kept in ``result.snapshots``.

    Returns
    -------
    SimResult
        ``status`` ``"partial"`` if the run stopped early (Newton failure,
        non-finite state, rotor in the AMB gap), with what it computed.
    """
    opt = options or SimOptions()
    h = opt.step_s
    law = HertzLaw.for_rig(sm.rig, opt.contact_form)
    st = state.copy() if state is not None else initial_state(sm, setup, law)
    t_start = st.t_s
    t_end = setup.start_s + setup.duration_s if state is None else st.t_s + setup.duration_s
    n_total = round((t_end - t_start) / h)
    chunk = max(1, round(opt.chunk_s / h))
    ratio = opt.free_ratio()
    contact_chunk = max(ratio, round(opt.contact_chunk_s / h / ratio) * ratio)
    n_rec_max = n_total // opt.record_every + 2
    ny, m = sm.ymat.shape[0], sm.bnl.shape[1]
    n_cols = 1 + ny + sm.n_tdb + m + 3 * sm.n_axes + 6 * sm.n_tdb + sm.out_rows.shape[0] + 1
    rec = np.zeros((n_rec_max, n_cols))
    acc = np.zeros(KL.N_ENERGY)
    stats = np.zeros(2 + KL.N_TDB_STATS * sm.n_tdb)
    stats[4 :: KL.N_TDB_STATS] = -1.0
    grav = sm.f_grav if setup.gravity else np.zeros(sm.n)
    law_e0 = float(hertz_energy(st.lam, law.a, law.b))
    e_start = stored_energy(sm, st) + law_e0
    state0 = st.copy()
    facs: dict[int, _Factor] = {}
    ctrls = {c: discrete_controller(sm, c * h) for c in {1, ratio}}
    y_idx, y_val = sparse_rows(sm.ymat)
    groups = _exo_groups(setup)
    e_pattern: tuple[np.ndarray, np.ndarray] | None = None
    status, message = KL.OK, ""
    done = 0
    n_rec = 0
    kernel_steps = 0
    prog = Progress(opt.progress_label, t_end - t_start, "s", opt.progress)
    snap_steps = sorted({round((ts - t_start) / h) for ts in (snapshot_times_s if snapshot_times_s is not None else [])})
    snap_steps = [k for k in snap_steps if 0 <= k <= n_total]
    snapshots: list[SimState] = []
    if snap_steps and snap_steps[0] == 0:
        snapshots.append(st.copy())
        snap_steps.pop(0)
    free = ratio > 1 and not _near_contact(sm, st, opt.guard_m, ratio * h)
    loop = _feedback_loop(sm, setup, opt)
    wall0 = time.perf_counter()
    while done < n_total:
        # a fixed step keeps the long chunks (and their rounding: y is taken from q at each chunk start)
        span = min(chunk if free or ratio == 1 else contact_chunk, n_total - done)
        if snap_steps:
            span = min(span, snap_steps[0] - done)
        # a free stretch starts on the free-step grid, so that samples stay evenly spaced
        c = ratio if free and done % ratio == 0 and span >= ratio else 1
        if c > 1:
            n_steps = span // c
        elif free and done % ratio:
            n_steps = min(span, ratio - done % ratio)
        else:
            n_steps = span
        hc = c * h
        t0 = t_start + done * h
        t = t0 + hc * np.arange(n_steps + 1)
        speed = setup.speed.speed(t)
        theta = setup.speed.angle(t)
        w_mid = float(speed[len(speed) // 2])
        fac = facs.get(c)
        if fac is None or abs(w_mid - fac.speed) > opt.speed_tolerance_rad_s:
            fac = facs[c] = _factor(sm, w_mid, hc)
        exo, dist = _exo_tables(sm, setup, t, theta, speed)
        if e_pattern is None:
            e_pattern = sparse_rows(dist.T)
        u_add, p_ext, follow = _input_tables(sm, setup, t, theta)
        par = _par(sm, law, opt, w_mid)
        par[KL.P_GUARD] = opt.guard_m if c > 1 else 0.0
        touched = float(np.sum(stats[2 :: KL.N_TDB_STATS]))
        steps = nr = 0
        code = KL.OK
        if loop is not None:
            loop.keyphasor.observe(t, theta)
        while steps < n_steps and code == KL.OK:
            # a strategy's update ends a stretch: its held command fills the rows that follow
            s1 = n_steps if loop is None else min(n_steps, steps + loop.steps_to_next(done + steps))
            if loop is not None:
                loop.update(done + steps, float(t[steps]), st.q, st.cur, st.piston)
                loop.apply(u_add[steps + 1 : s1 + 1], p_ext[steps + 1 : s1 + 1])
            code, k_steps, k_rec = K.run_steps(
                s1 - steps,
                hc,
                float(t[steps]),
                st.q,
                st.v,
                st.a,
                fac.dia,
                fac.bw,
                *fac.blocks,
                fac.sinv,
                fac.zt,
                y_idx,
                y_val,
                grav,
                e_pattern[0],
                e_pattern[1],
                groups,
                exo[steps:],
                st.ctrl_z,
                *ctrls[c],
                st.cur,
                st.usat,
                u_add[steps:],
                sm.tdb_dofs,
                sm.axis_tdb,
                st.piston,
                st.demand,
                p_ext[steps:],
                follow[steps:],
                st.f_nl,
                st.lam,
                par,
                sm.out_rows,
                rec[n_rec + nr :],
                opt.record_every // c,
                done // c + steps,
                acc,
                opt.newton_tol,
                stats,
            )
            steps += k_steps
            nr += k_rec
        kernel_steps += steps
        if code == KL.NEAR_CONTACT:
            code, free = KL.OK, False
        elif ratio > 1 and c == 1 and n_steps == span:
            quiet = float(np.sum(stats[2 :: KL.N_TDB_STATS])) == touched
            free = free or (quiet and not _near_contact(sm, st, opt.guard_m, ratio * h))
        steps *= c
        done += steps
        n_rec += nr
        st.t_s = t_start + done * h
        if snap_steps and done == snap_steps[0] and code == KL.OK:
            snapshots.append(st.copy())
            snap_steps.pop(0)
        prog.update(st.t_s - t_start, f"contact {'/'.join(f'{x:.0f}' for x in st.lam)} N")
        if code != KL.OK:
            status = code
            message = {
                KL.NEWTON_FAILED: "the Newton iteration on the bearing and contact forces did not converge",
                KL.NONFINITE: "the state became NaN or infinite",
                KL.AMB_GAP_EXCEEDED: (
                    f"an AMB axis displacement passed {opt.amb_gap_fraction:.0%} of the AMB clearance (diverged)"
                ),
            }[code] + f" at t = {st.t_s:.6f} s"
            break
    wall = time.perf_counter() - wall0
    prog.close()
    energy = energy_audit(sm, state0, st, acc, e_start, law)
    channels, units = build_channels(sm, rec[:n_rec], setup, opt)
    return SimResult(
        channels=channels,
        units=units,
        status="complete" if status == KL.OK else "partial",
        message=message,
        wall_time_s=wall,
        simulated_time_s=st.t_s - t_start,
        steps=kernel_steps,
        newton_iterations_mean=float(stats[0] / max(kernel_steps, 1)),
        newton_iterations_max=int(stats[1]),
        contact_stats={name: _tdb_stats(stats, j, st.t_s - t_start) for j, name in enumerate(sm.tdb_names)},
        energy=energy,
        final_state=st,
        metadata=dict(metadata or {}),
        options=replace(opt),
        snapshots=snapshots,
    )


def _tdb_stats(stats: np.ndarray, j: int, simulated_s: float) -> dict[str, Any]:
    """The kernel's per-step contact statistics of TDB ``j``, named."""
    b = 2 + KL.N_TDB_STATS * j
    touched = stats[b + 2] >= 0
    return {
        "contact_time_s": float(stats[b]),
        "contact_fraction": float(stats[b] / max(simulated_s, 1e-300)),
        "last_contact_s": float(stats[b + 1]) if touched else None,
        "first_contact_s": float(stats[b + 2]) if touched else None,
        "peak_contact_force_N": float(stats[b + 3]),
        # the first impact when the run starts out of contact: later impacts
        # of a bouncing or rubbing rotor are sensitive at rounding level
        "first_contact_peak_force_N": float(stats[b + 4]),
    }


def _near_contact(sm: SimModel, st: SimState, guard_m: float, step_s: float) -> bool:
    """:func:`relev.model.simulation.kernel.near_contact` of a state."""
    return bool(K.near_contact(sm.ymat @ st.q, sm.ymat @ st.v, st.lam, sm.n_axes, sm.rig.tdb.clearance_m, guard_m, step_s))


def _feedback_loop(sm: SimModel, setup: SimSetup, opt: SimOptions) -> FeedbackLoop | None:
    """The run's strategies on their sampled loop, or None without any."""
    if not setup.strategies:
        return None
    if opt.free_ratio() > 1:
        raise ValueError("feedback strategies run on a fixed step: leave SimOptions.free_step_s at None")
    rig = sm.rig
    layout = Layout(
        tuple(sm.axis_names),
        tuple(sm.tdb_names),
        np.array(sm.axis_tdb),
        rig.tdb.clearance_m,
        rig.tdb.stroke_radial_m,
        rig.amb.bias_current_a,
        opt.step_s,
    )
    return FeedbackLoop(setup.strategies, setup.sensors, layout, sm.ymat)


def _exo_groups(setup: SimSetup) -> np.ndarray:
    return np.array([0] * (2 * len(setup.unbalance.disks)) + [1] * (2 * len(setup.disturbances)), dtype=np.int64)
