"""The paper's two recovery strategies as reusable controllers.

* **TDB follow-the-rotor**: each activated TDB's piston demand is the rotor
  displacement at that TDB, limited to the 0.1 mm radial stroke — the TDB
  moves along the rotor displacement direction at all times. The law runs in
  the simulator kernel (:class:`relev.model.simulation.inputs.FollowSchedule`).
* **Synchronous AMB compensation**: additive synchronous currents on the AMB
  axes whose linear effect at the TDB stations cancels that of the unbalance
  of chosen disks. The currents come from influence coefficients of the
  linearised closed loop (rotor, AMB law, controller, actuator) at the
  running speed.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> from relev.model.unbalance import Unbalance
>>> rig = load_rig(); rotor = build_rotor(rig)
>>> ub = Unbalance.on_disks(rig, {"disk2": 10e-3, "disk3": 10e-3})
>>> sc = synchronous_compensation(rotor, rig, ub, 900.0, 1.8, 2.2)
>>> len(sc.coefficients_a)
4
"""

from __future__ import annotations

import numpy as np

from relev.model.linear_system import controlled_system
from relev.model.rig import Rig
from relev.model.rotor import Rotor
from relev.model.simulation.assembly import SimModel
from relev.model.simulation.inputs import FollowSchedule, SimSetup, SpeedProfile, SynchronousCurrent
from relev.model.simulation.result import SimResult
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.simulation.state import SimState
from relev.model.unbalance import Unbalance


def tdb_follow(tdb: str, start_s: float, stop_s: float = float("inf"), gain: float = 1.0) -> FollowSchedule:
    """The paper's TDB motion control from ``start_s`` (demand = gain x rotor position)."""
    return FollowSchedule(tdb, start_s, stop_s, gain)


def influence_coefficients(
    rotor: Rotor, rig: Rig, speed_rad_s: float, targets: tuple[str, ...] | None = None
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Complex synchronous response at the target stations per unit input.

    Returns ``(T_current, T_force, rows)``: ``T_current`` is ``(2 n_t, n_axes)``
    (m/A), the (x, y) response phasors to an additive current ``Re(e^{j Omega t})``
    on each AMB axis; ``T_force`` is ``(2 n_t, n_dof)`` (m/N) for a force
    phasor on the rotor coordinates.
    """
    targets = targets or tuple(f"tdb_{s.name}" for s in rig.tdb.stations)
    cl = controlled_system(rotor, rig)
    a = cl.A(speed_rad_s)
    lhs = 1j * speed_rad_s * np.eye(cl.n_states) - a
    rows = np.vstack([rotor.translation_map(t) for t in targets])
    out = np.zeros((rows.shape[0], cl.n_states))
    out[:, : rotor.n_dof] = rows
    xi = np.linalg.solve(lhs, cl.B_current)
    xf = np.linalg.solve(lhs, cl.B_force)
    names = [f"{t}_{c}" for t in targets for c in "xy"]
    return out @ xi, out @ xf, names


def synchronous_compensation(
    rotor: Rotor,
    rig: Rig,
    unbalance: Unbalance,
    speed_rad_s: float,
    start_s: float,
    stop_s: float,
    targets: tuple[str, ...] | None = None,
    ramp_s: float = 0.0,
    max_current_fraction: float = 0.6,
) -> SynchronousCurrent:
    """AMB currents cancelling the linear TDB response to ``unbalance``.

    With as many target coordinates as AMB axes the cancellation is exact in
    the linear model; otherwise it is a least-squares fit. If the exact
    currents exceed ``max_current_fraction`` of the bias current (headroom is
    left for the feedback current, which adds to them before the amplifier
    saturates), they are scaled down to that limit: a partial compensation,
    whose fraction is kept in ``SynchronousCurrent.fraction``.
    """
    t_i, t_f, _ = influence_coefficients(rotor, rig, speed_rad_s, targets)
    c, fraction = cancelling_currents(t_i, t_f @ unbalance.phasor(rotor, speed_rad_s), rig, max_current_fraction)
    return SynchronousCurrent(tuple(complex(x) for x in c), start_s, stop_s, ramp_s, fraction)


def cancelling_currents(
    t_current: np.ndarray, response_m: np.ndarray, rig: Rig, max_current_fraction: float
) -> tuple[np.ndarray, float]:
    """AMB current phasors (A, per axis) whose response through ``t_current``
    (m/A, :func:`influence_coefficients`) cancels ``response_m`` (least
    squares), scaled down to ``max_current_fraction`` of the bias current if
    larger; and the fraction of the exact currents kept (1 if unscaled)."""
    c, *_ = np.linalg.lstsq(t_current, -np.asarray(response_m), rcond=None)
    limit = max_current_fraction * rig.amb.bias_current_a
    peak = float(np.max(np.abs(c)))
    fraction = min(1.0, limit / peak) if peak > 0 else 1.0
    return c * fraction, fraction


PAPER_STAGGER_S = 0.3
"""Delay of the second TDB in the staggered strategy (paper: 1.7 s and 2.0 s)."""
SYNC_WINDOW_S = (0.1, 0.5)
"""Synchronous AMB forces, relative to the strategy start (paper: 1.8-2.2 s after a 1.7 s start)."""
PAPER_STRATEGIES = ("tdb_together", "tdb_staggered", "tdb_staggered_amb_sync")


def paper_strategy(
    name: str,
    rotor: Rotor,
    rig: Rig,
    unbalance: Unbalance,
    speed_rad_s: float,
    start_s: float,
    first_tdb: str,
    sync_disks: tuple[str, ...] = ("disk2", "disk3"),
) -> tuple[list[FollowSchedule], list[SynchronousCurrent]]:
    """The TDB schedules and AMB inputs of one of :data:`PAPER_STRATEGIES`.

    The staggered strategies move ``first_tdb`` (the rubbing one) first and
    the other :data:`PAPER_STAGGER_S` later; the synchronous currents cancel
    the unbalance of ``sync_disks`` during :data:`SYNC_WINDOW_S`.
    """
    if name not in PAPER_STRATEGIES:
        raise ValueError(f"unknown strategy {name!r}; expected one of {', '.join(PAPER_STRATEGIES)}")
    names = [t.name for t in rig.tdb.stations]
    if name == "tdb_together":
        return [tdb_follow(t, start_s) for t in names], []
    follow = [tdb_follow(first_tdb, start_s)] + [tdb_follow(t, start_s + PAPER_STAGGER_S) for t in names if t != first_tdb]
    if name == "tdb_staggered":
        return follow, []
    a, b = SYNC_WINDOW_S
    sub = unbalance.subset(sync_disks)
    return follow, [synchronous_compensation(rotor, rig, sub, speed_rad_s, start_s + a, start_s + b)]


def run_paper_strategies(
    sm: SimModel,
    rotor: Rotor,
    unbalance: Unbalance,
    speed_rad_s: float,
    state: SimState,
    start_s: float,
    duration_s: float,
    first_tdb: str,
    options: SimOptions | None = None,
    names: tuple[str, ...] = PAPER_STRATEGIES,
) -> dict[str, SimResult]:
    """Each of ``names`` (:data:`PAPER_STRATEGIES`) from ``state``, started at
    ``start_s`` (at or after the state's time) and run for ``duration_s``.

    The shared step of every study that compares with the paper: the rub
    state of a scenario, a sweep point, a robustness sample or an OCP case.
    """
    opt = options or SimOptions(progress=False)
    speed = SpeedProfile.constant(speed_rad_s)
    span = start_s - float(state.t_s) + duration_s
    out = {}
    for name in names:
        follow, inputs = paper_strategy(name, rotor, sm.rig, unbalance, speed_rad_s, start_s, first_tdb)
        out[name] = simulate(sm, SimSetup(span, speed, unbalance, True, follow=follow, inputs=inputs), opt, state)
    return out
