"""Everything an OCP needs from the high-fidelity simulator.

* the persistent-rub state at the OCP's start, reached as the paper does (the
  contact-free orbit, then a disturbance), and its zero-input continuation
  over the horizon (the reference the OCP must beat);
* an initial guess sampled at the shooting nodes: with TDB inputs, both TDBs
  follow the rotor for ``guess_follow_revolutions`` and are released before
  the final revolution (a heuristic recovery); with AMB inputs only, the
  zero-input continuation; after a contact window, the contact-free orbit
  (:func:`spliced_nodes`);
* the contact-free orbit state at the phases of the nodes the terminal
  condition holds (:attr:`relev.ocp.case.Case.orbit_nodes`: the final node, or all
  of the final revolutions), from a run that never touches the TDBs;
* all of it projected onto the OCP's reduced coordinates.

Examples
--------
>>> from relev.ocp.case import load_case
>>> c = load_case("m22g")
>>> round(c.ocp_start_s, 3)
1.0
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from relev.model.rig import Rig
from relev.model.rotor import RotorModel
from relev.model.simulation.assembly import SimModel
from relev.model.simulation.inputs import FollowSchedule, SimSetup, SpeedProfile, TimeTable
from relev.model.simulation.result import SimResult
from relev.model.simulation.rub import RubState, bring_into_rub
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.simulation.state import SimState
from relev.ocp.case import Case
from relev.ocp.dynamics import OcpModel, build_ocp_model, state_from_simulation

ORBIT_SETTLE_S = 0.3


@dataclass
class OcpSetup:
    """What the OCP of a case starts from (:func:`prepare`); states in the
    OCP's reduced coordinates (``x_*``, SI units per coordinate), contact
    forces in N, times in s.

    Attributes
    ----------
    rub_state : SimState
        The simulator's state where the OCP starts.
    rub_run, zero_input_run, guess_run : SimResult
        The run into rub, its continuation over the horizon without inputs
        (the reference), and the initial guess's run.
    t0_s : float
        Simulation time of the OCP's first node (s).
    x_init : ndarray, (n_x,)
        The rub state in the OCP's coordinates.
    x_guess, lam_guess_n, u_guess : ndarray
        The initial guess at the nodes: states, contact forces (N) per TDB,
        inputs (four AMB currents in A, four piston demands in m).
    orbit_state : SimState
        The contact-free orbit's state at the phase of the final node.
    """

    case: Case
    model: OcpModel
    rub_state: SimState
    rub_run: SimResult
    zero_input_run: SimResult
    guess_run: SimResult
    t0_s: float
    x_init: np.ndarray
    x_guess: np.ndarray
    lam_guess_n: np.ndarray
    u_guess: np.ndarray
    x_orbit: np.ndarray
    """The contact-free orbit at the phases of :attr:`relev.ocp.case.Case.orbit_nodes` (``n_x x m``)."""
    orbit_state: SimState
    """The contact-free orbit's state at the phase of the final node."""

    @property
    def x_orbit_final(self) -> np.ndarray:
        """The contact-free orbit at the phase of the final node: the terminal target."""
        return self.x_orbit[:, -1]

    @property
    def rubbing(self) -> list[str]:
        """The TDBs in contact (force above 0 N) where the OCP starts."""
        return [n for n, v in zip(self.model.tdb_names, self.rub_state.lam) if v > 0]

    @property
    def nothing_to_recover(self) -> bool:
        """No TDB in contact where the OCP starts, and none touched over the
        horizon without inputs: the rotor came out of the blow by itself."""
        return not self.rubbing and self.zero_input_run.contact_free_at_end

    @property
    def first_tdb(self) -> str:
        """The TDB to move first: the most loaded one in contact at the start,
        else the one that takes the most contact force when nothing is done."""
        if self.rubbing:
            return max(self.rubbing, key=lambda n: float(self.rub_state.lam[self.model.tdb_names.index(n)]))
        t = self.zero_input_run.time_s
        return self.zero_input_run.most_loaded_tdb(float(t[0]), float(t[-1]))


def prepare(
    case: Case,
    rig: Rig,
    rotor: RotorModel,
    sm: SimModel,
    options: SimOptions | None = None,
    guess_inputs: TimeTable | None = None,
) -> OcpSetup:
    """Bring the rotor into rub as the case says, then :func:`plan_from` that
    state (with ``guess_inputs`` for the initial guess, if given).

    Parameters
    ----------
    case
        The case: speed (rad/s), unbalance (kg), disturbance (N, s), settling (s), OCP.
    rig, rotor, sm
        The rig, its FE rotor and its simulator model.
    options
        Simulator options (default: the simulator's, without progress).
    guess_inputs
        Inputs (A, m) whose simulation from the rub state is the initial
        guess (a warm start), in place of the follow-the-rotor heuristic.

    Returns
    -------
    OcpSetup
        The rub state and its runs, the initial guess and the orbit targets.
    """
    opt = options or SimOptions(progress=False)
    return plan_from(case, rig, rotor, sm, case_rub(case, rig, sm, opt).run, opt, guess_inputs)


def case_rub(case: Case, rig: Rig, sm: SimModel, options: SimOptions | None = None) -> RubState:
    """The case's disturbance from the contact-free orbit and its settling
    (:func:`relev.model.simulation.rub.bring_into_rub`): where the OCP starts.

    Parameters
    ----------
    case
        The case: its speed (rad/s), unbalance (kg), disturbance (N from
        ``start_s`` for ``duration_s``, s) and ``settle_s`` (s).
    rig, sm
        The rig and its simulator model.
    options
        Simulator options (default: the simulator's, without progress).

    Returns
    -------
    RubState
        The run from t = 0 to :attr:`relev.ocp.case.Case.ocp_start_s`; its
        final state, the TDBs in contact there and the most loaded one.

    Raises
    ------
    RuntimeError
        The run stopped early (the rotor reached the AMB pole faces, or a
        numerical failure).
    """
    speed = SpeedProfile.constant(case.speed_rad_s)
    rub = bring_into_rub(sm, case.unbalance.unbalance(rig), speed, case.disturbance, case.settle_s, options)
    if rub.stopped:
        raise RuntimeError(f"bringing case {case.name} into rub failed: {rub.run.message}")
    return rub


def spliced_nodes(case: Case, warm: bool) -> np.ndarray:
    """The nodes whose guess is the contact-free orbit: those after the contact
    window, for a guess from the follow-the-rotor heuristic (none for a warm
    start, without a window, or where the case turns it off with
    ``guess_orbit_after_window``).

    The heuristic is still in rub when the window ends (22 g: 8 um into the
    clearance between the nodes after a one-revolution window; 24 g: 25 um
    after three), where the NLP allows no contact: from that guess the 24 g
    case's first stage diverged in FATROP and in IPOPT alike. After the
    window the guess is therefore the orbit the terminal conditions aim for,
    with no force and no input; the one defect left is at the window's end.
    ``docs/solver.md`` gives what it changes in each case measured.
    """
    if warm or case.contact_revolutions == 0 or not case.guess_orbit_after_window:
        return np.zeros(0, dtype=int)
    return np.arange(case.fine_intervals + 1, case.n_intervals + 1)


def plan_from(
    case: Case,
    rig: Rig,
    rotor: RotorModel,
    sm: SimModel,
    rub: SimResult,
    options: SimOptions | None = None,
    guess_inputs: TimeTable | None = None,
) -> OcpSetup:
    """Everything the OCP needs to start from the final state of ``rub``.

    ``sm`` and ``rig`` are the planner's model of the plant: the case's
    nominal unbalance and friction, whatever produced ``rub``. That is what
    a re-plan from a measured state (:mod:`relev.ocp.robustness`) relies on.

    ``guess_inputs`` (for instance a trajectory solved before) replaces the
    follow-the-rotor heuristic of the initial guess: the guess is then the
    planner's simulation of those inputs from the measured state.
    """
    opt = options or SimOptions(progress=False)
    ub = case.unbalance.unbalance(rig)
    speed = SpeedProfile.constant(case.speed_rad_s)
    s0 = rub.final_state
    t0 = float(s0.t_s)
    node_t = t0 + case.node_times_s
    cont = simulate(sm, SimSetup(case.horizon_s, speed, ub, True), opt, state=s0)
    follow = []
    if case.inputs != "amb" and guess_inputs is None:
        stop = t0 + min(case.guess_follow_revolutions, case.horizon_revolutions - 1) * case.revolution_s
        follow = [FollowSchedule(t.name, t0, stop) for t in rig.tdb.stations]
    inputs = [] if guess_inputs is None else [guess_inputs]
    guess = simulate(
        sm, SimSetup(case.horizon_s, speed, ub, True, follow=follow, inputs=inputs), opt, state=s0, snapshot_times_s=node_t
    )
    om = build_ocp_model(
        rig,
        rotor,
        case.speed_rad_s,
        case.unbalance.masses,
        case.reduction_cutoff_rad_s,
        phases_deg=case.unbalance.phases,
    )
    n_full = rotor.n_dof
    snaps = guess.snapshots
    if len(snaps) != len(node_t):
        raise RuntimeError(f"the initial-guess run stopped early: {guess.message}")
    x_guess = np.column_stack([state_from_simulation(om, s, n_full, case.speed_rad_s * s.t_s) for s in snaps])
    lam_guess = np.column_stack([s.lam for s in snaps])
    e = om.axis_tdb
    u_guess = np.zeros((8, len(snaps)))
    amb = None if guess_inputs is None else guess_inputs.amb_current_a(node_t, case.speed_rad_s * node_t)
    if amb is not None:
        u_guess[:4] = amb.T
    for k, s in enumerate(snaps):
        u_guess[4:, k] = np.concatenate([e @ s.demand[2 * j : 2 * j + 2] for j in range(2)])
    # free orbit at the phases of the held nodes (and, for the guess, of every
    # node after the contact window): the same phase modulo one revolution
    t_final = node_t[-1]
    n_rev = np.ceil((ORBIT_SETTLE_S) / case.revolution_s)
    t_orbit = float(n_rev * case.revolution_s + (t_final % case.revolution_s))
    splice = spliced_nodes(case, guess_inputs is not None)
    wanted = np.union1d(case.orbit_nodes[:-1], splice[:-1]).astype(int)
    free = simulate(sm, SimSetup(t_orbit, speed, ub, True), opt, snapshot_times_s=t_orbit - (t_final - node_t[wanted]))
    if free.partial or not free.contact_free_between(0.0, t_orbit) or len(free.snapshots) != len(wanted):
        raise RuntimeError(f"case {case.name}: no contact-free orbit at {case.speed_rad_s} rad/s to aim for")
    # a snapshot is taken at the simulator step nearest the node's phase (within
    # half a step: under 2 um along a 0.3 mm orbit at 1170 rad/s); its
    # oscillator takes the phase of that step
    on_orbit = dict(zip(wanted.tolist(), [(s, float(s.t_s) - t_orbit + t_final) for s in free.snapshots]))
    on_orbit[len(node_t) - 1] = (free.final_state, t_final)
    x_on = {k: state_from_simulation(om, s, n_full, case.speed_rad_s * t) for k, (s, t) in on_orbit.items()}
    x_orbit = np.column_stack([x_on[int(k)] for k in case.orbit_nodes])
    for k in splice:
        x_guess[:, k] = x_on[int(k)]
    lam_guess[:, splice] = 0.0
    u_guess[:, splice] = 0.0
    x_init = state_from_simulation(om, s0, n_full, case.speed_rad_s * t0)
    return OcpSetup(case, om, s0, rub, cont, guess, t0, x_init, x_guess, lam_guess, u_guess, x_orbit, free.final_state)
