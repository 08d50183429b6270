"""A solved recovery played in the high-fidelity simulator, on the FE rotor and on the OCP's
reduced rotor, and the paper's strategies run from the same rub state for comparison."""

from __future__ import annotations

from typing import TYPE_CHECKING

from relev.analysis.strategies import run_paper_strategies
from relev.model.rig import Rig
from relev.model.rotor import RotorModel
from relev.model.simulation.assembly import SimModel, build_sim_model
from relev.model.simulation.inputs import SimSetup, SpeedProfile
from relev.model.simulation.reduced import reduced_state
from relev.model.simulation.result import SimResult
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.simulation.state import SimState
from relev.model.trajectory import InputTrajectory
from relev.ocp.case import Case

if TYPE_CHECKING:
    from relev.ocp.recover import Recovery


def replay(rec: Recovery, sm: SimModel, tr: InputTrajectory, progress: bool = False, state: SimState | None = None) -> SimResult:
    """``tr`` open-loop on ``sm`` from the case's rub state (or ``state``, in
    ``sm``'s coordinates) for the horizon plus ``replay_extra_s``.

    Returns
    -------
    SimResult
        The run from the OCP start (s), with a snapshot of the state at the
        end of the horizon; contact forces in N, displacements in m.
    """
    case = rec.case
    rig = rec.setup.model.rig
    meta = {"rig_hash": rig.hash, "case": case.name, "inputs": "optimal trajectory"}
    opt = SimOptions(progress=progress, progress_label=f"replay {case.name}")
    # the state where the inputs end, for the integral wind-up it leaves
    start = rec.setup.rub_state if state is None else state
    return simulate(sm, replay_setup(case, rig, tr), opt, start, meta, snapshot_times_s=[rec.t0 + case.horizon_s])


def replay_setup(case: Case, rig: Rig, tr: InputTrajectory) -> SimSetup:
    """The replay of ``tr`` from the case's OCP start: the horizon plus
    ``replay_extra_s``, the inputs at zero after the file's end.

    Returns
    -------
    SimSetup
        Duration (s), the case's constant speed (rad/s) and unbalance,
        gravity, and the trajectory as the only input source.
    """
    speed = SpeedProfile.constant(case.speed_rad_s)
    return SimSetup(case.horizon_s + case.replay_extra_s, speed, case.unbalance.unbalance(rig), True, inputs=[tr.to_table()])


def replay_on_ocp_rotor(rec: Recovery, tr: InputTrajectory) -> SimResult:
    """The replay with the OCP's reduced rotor in place of the FE rotor,
    everything else the simulator's, from the rub state projected onto it.

    Between the prediction and the replay lie the rotor reduction and the
    rest of the OCP model (node spacing, the contact compliance, the rounded
    saturation); this run falls between the two, so the summary says which
    share of a miss is the reduction's.

    Returns
    -------
    SimResult
        As :func:`replay`: the run from the OCP start (s), forces in N.
    """
    red = rec.setup.model.reduced
    return replay(rec, build_sim_model(rec.setup.model.rig, red), tr, state=reduced_state(rec.setup.rub_state, red))


def paper_strategies(rec: Recovery, rig: Rig, rotor: RotorModel, sm: SimModel, duration_s: float = 1.0) -> dict[str, SimResult]:
    """The paper's strategies (:data:`relev.analysis.strategies.PAPER_STRATEGIES`)
    from the OCP's rub state, the most loaded TDB moving first.

    Parameters
    ----------
    duration_s
        Length of each run (s).

    Returns
    -------
    dict
        Strategy name -> its :class:`SimResult` from the OCP start.
    """
    case, su = rec.case, rec.setup
    ub = case.unbalance.unbalance(rig)
    state = su.rub_state
    return run_paper_strategies(sm, rotor, ub, case.speed_rad_s, state, float(state.t_s), duration_s, su.first_tdb)
