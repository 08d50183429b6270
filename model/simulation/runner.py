"""Running a high-fidelity simulation: initial state, chunks, checks, records.

The run advances in chunks (``SimOptions.chunk_s``). Between chunks the
runner tabulates the exogenous inputs, refactors the linear part when the
speed has moved by more than ``speed_tolerance_rad_s`` (the gyroscopic and
circulatory terms use the speed of the chunk; the unbalance uses the exact
``Omega(t)`` and ``Omega'(t)``), reports progress and stops on a failed
Newton solve, a non-finite state, or a rotor outside the AMB gap. A stopped
run keeps everything computed so far and is marked partial. With a free step
(``SimOptions.free_step_s``) the chunks clear of contact take the longer
step and end where a TDB gap closes in; with a rub step
(``SimOptions.rub_step_s``) the chunks of a sustained contact take theirs
and end where the contacts change; the chunks in and near contact otherwise
take ``step_s`` (:meth:`SimOptions.adaptive` sets all three).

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

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from relev.model.contact import HertzLaw
from relev.model.progress import Progress
from relev.model.simulation import kernel as K
from relev.model.simulation import kernel_layout as KL
from relev.model.simulation.assembly import SimModel, discrete_controller
from relev.model.simulation.energy import energy_audit, stored_energy
from relev.model.simulation.feedback import FeedbackLoop, Layout
from relev.model.simulation.inputs import SimSetup
from relev.model.simulation.kernel_parts import contact_changed, near_contact
from relev.model.simulation.nonlinear_forces import hertz_energy
from relev.model.simulation.options import SimOptions
from relev.model.simulation.result import SimResult, build_channels
from relev.model.simulation.state import SimState, initial_state
from relev.model.simulation.step_tables import (
    Factor,
    exo_distribution,
    exo_groups,
    exo_tables,
    input_tables,
    kernel_parameters,
    linear_factor,
    sparse_rows,
)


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
    rub_ratio = opt.rub_ratio()
    grid = math.lcm(ratio, rub_ratio)
    contact_chunk = max(grid, round(opt.contact_chunk_s / h / grid) * grid)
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
    facs: dict[int, Factor] = {}
    ctrls = {c: discrete_controller(sm, c * h) for c in {1, ratio, rub_ratio}}
    y_idx, y_val = sparse_rows(sm.ymat)
    out_pattern = sparse_rows(sm.out_rows)
    groups = exo_groups(setup)
    e_pattern = sparse_rows(exo_distribution(sm, setup).T)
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
    ratios = {KL.STRETCH_ALL: 1, KL.STRETCH_FREE: ratio, KL.STRETCH_RUB: rub_ratio}
    adaptive = ratio > 1 or rub_ratio > 1
    # STRETCH_ALL: in or near contact, at step_s
    mode = KL.STRETCH_FREE if ratio > 1 and not _near_contact(sm, st, opt.guard_m, ratio * h) else KL.STRETCH_ALL
    loop = _feedback_loop(sm, setup, opt)
    par0 = kernel_parameters(sm, law, opt)
    wall0 = time.perf_counter()
    while done < n_total:
        # a fixed step keeps the long chunks (and their rounding: y is taken from q at each chunk start)
        span = min(contact_chunk if adaptive and mode == KL.STRETCH_ALL else chunk, n_total - done)
        if snap_steps:
            span = min(span, snap_steps[0] - done)
        r = ratios[mode]
        # a longer step starts on its own grid, so that samples stay evenly spaced
        c = r if r > 1 and done % r == 0 and span >= r else 1
        if c > 1:
            n_steps = span // c
        elif r > 1 and done % r:
            n_steps = min(span, r - done % r)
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
            fac = facs[c] = linear_factor(sm, w_mid, hc)
        exo = exo_tables(setup, t, theta, speed)
        u_add, p_ext, follow = input_tables(sm, setup, t, theta)
        par = par0.copy()
        par[KL.P_OMEGA] = w_mid
        par[KL.P_STRETCH] = mode if c > 1 else KL.STRETCH_ALL
        touched = stats[2 :: KL.N_TDB_STATS].copy()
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
                *out_pattern,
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
        if code in (KL.NEAR_CONTACT, KL.CONTACT_CHANGED):
            code, mode = KL.OK, KL.STRETCH_ALL
        elif adaptive and mode == KL.STRETCH_ALL and n_steps == span:
            mode = _next_stretch(sm, st, opt, stats[2 :: KL.N_TDB_STATS] - touched, span * h)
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
    energy = energy_audit(sm, state0, st, acc, e_start, law, opt.energy_audit)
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


def _next_stretch(sm: SimModel, st: SimState, opt: SimOptions, contact_s: np.ndarray, span_s: float) -> int:
    """The stretch after ``span_s`` of steps at ``step_s`` in which the TDBs were in contact for
    ``contact_s``: free if none touched and none is near (the free stretch's own stop rule,
    :func:`near_contact`, does not hold); rub if each was in contact throughout or not at all, at
    least one throughout, and the rub stretch's stop rule (:func:`contact_changed` on those in
    contact throughout) does not hold; else every step again."""
    throughout = contact_s >= span_s * (1.0 - 1e-9)
    untouched = contact_s == 0.0
    y, yd = sm.ymat @ st.q, sm.ymat @ st.v
    ct, guard = sm.rig.tdb.clearance_m, opt.guard_m
    free, rub = opt.free_ratio(), opt.rub_ratio()
    if free > 1 and untouched.all() and not near_contact(y, yd, st.lam, sm.n_axes, ct, guard, free * opt.step_s):
        return KL.STRETCH_FREE
    sustained = rub > 1 and throughout.any() and (throughout | untouched).all()
    if sustained and not contact_changed(y, yd, st.lam, throughout, sm.n_axes, ct, guard, rub * opt.step_s):
        return KL.STRETCH_RUB
    return KL.STRETCH_ALL


def _near_contact(sm: SimModel, st: SimState, guard_m: float, step_s: float) -> bool:
    """:func:`relev.model.simulation.kernel_parts.near_contact` of a state."""
    return bool(near_contact(sm.ymat @ st.q, sm.ymat @ st.v, st.lam, sm.n_axes, sm.rig.tdb.clearance_m, guard_m, step_s))


def _feedback_loop(sm: SimModel, setup: SimSetup, opt: SimOptions) -> FeedbackLoop | None:
    """The run's strategies on their sampled loop, or None without any."""
    if not setup.strategies:
        return None
    if opt.free_ratio() > 1 or opt.rub_ratio() > 1:
        raise ValueError("feedback strategies run on a fixed step: leave SimOptions.free_step_s and rub_step_s at None")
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
