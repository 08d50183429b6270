"""The robustness study's closed-loop arm: the case re-planned from the plant measured at the keyphasor instant.

:class:`relev.ocp.replan.Replanner` solves the case's OCP again from the
measured state, on the planner's nominal model; the new solution is played
on the perturbed plant (``optimal_replanned`` in :mod:`relev.ocp.robustness`).
"""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING, Any

from relev.model.rig import Rig
from relev.model.rotor import RotorModel
from relev.model.simulation.assembly import SimModel
from relev.model.simulation.inputs import SpeedProfile, TimeTable
from relev.model.simulation.result import RECOVERED_WINDOW_S, SimResult
from relev.model.simulation.runner import SimOptions
from relev.model.trajectory import InputTrajectory
from relev.model.unbalance import Unbalance
from relev.ocp.case import Case
from relev.ocp.perturbation import keyed_state, play
from relev.ocp.recover import solve_setup, trajectory_of
from relev.ocp.replan import Replanner
from relev.ocp.solver import SolverOptions, options_for
from relev.ocp.start import prepare

if TYPE_CHECKING:
    from relev.ocp.robustness import Job

REPLAN_STAGE_WALL_S = 100.0
REPLAN_MAX_ITER = 300


def replan_options(case: Case) -> SolverOptions:
    """Solver settings of a re-plan (:class:`relev.ocp.replan.Replanner`):
    the case's, with each stage held to :data:`REPLAN_MAX_ITER` iterations
    and :data:`REPLAN_STAGE_WALL_S`, so a sample's solve is bounded."""
    return dataclasses.replace(options_for(case, False), max_iter=REPLAN_MAX_ITER, max_wall_time_s=REPLAN_STAGE_WALL_S)


_REPLANNERS: dict[tuple[Any, ...], Replanner] = {}


def replanner(job: Job, case: Case, models: tuple[Rig, RotorModel, SimModel], opt: SimOptions) -> Replanner:
    """The job's re-planner, made once per process: the nominal plan solved
    again from the job's trajectory (a warm start), for its NLP and multipliers.

    Raises
    ------
    RuntimeError
        If the nominal warm solve does not converge.
    """
    key = (job.case_path, job.rig_path, job.trajectory_path, job.step_s)
    if key not in _REPLANNERS:
        rig, rotor, sm = models
        tr = InputTrajectory.read(job.trajectory_path, rig, job.allow_other_rig)
        options = dataclasses.replace(replan_options(case), keep_solvers=True)
        su = prepare(case, rig, rotor, sm, opt, guess_inputs=tr.to_table())
        rec = solve_setup(su, progress=False, attempts=[options], guess=tr)
        if not rec.solution.success:
            raise RuntimeError(f"the nominal plan's warm solve did not converge ({rec.solution.status})")
        _REPLANNERS.clear()
        _REPLANNERS[key] = Replanner(rec, rig, rotor, sm, options, opt)
    return _REPLANNERS[key]


def replanned(
    job: Job,
    case: Case,
    models: tuple[Rig, RotorModel, SimModel],
    sm_plant: SimModel,
    ub: Unbalance,
    rub: SimResult,
    keyed: TimeTable,
    opt: SimOptions,
) -> dict[str, Any]:
    """The closed-loop arm: measure the plant at the keyphasor instant
    ``keyed.offset_s``, re-solve from there (:meth:`relev.ocp.replan.Replanner.plan`),
    play the new solution."""
    speed = SpeedProfile.constant(case.speed_rad_s)
    measured = keyed_state(sm_plant, ub, speed, rub, keyed, opt)
    out: dict[str, Any] = {"optimal_replanned_success": False, "optimal_replanned_peak_N": None}
    try:
        planner = replanner(job, case, models, opt)
        wall = time.perf_counter()
        rec = planner.plan(measured, keyed)
    except RuntimeError as e:
        return {**out, "replan_converged": False, "replan_message": str(e)}
    sol = rec.solution
    out.update(
        replan_converged=sol.success,
        replan_status=sol.status,
        replan_iterations=[[st.iterations for st in a.stages] for a in rec.attempts],
        replan_solve_s=time.perf_counter() - wall,
        replan_predicted_peak_N=sol.predicted_peak_contact_force_N,
    )
    if not sol.success:
        return out
    table = trajectory_of(rec).to_table()
    run = play(sm_plant, speed, ub, table, keyed.offset_s + case.horizon_s + RECOVERED_WINDOW_S, opt, measured.final_state)
    peak = max(run.peak_contact_force_N, measured.peak_contact_force_N if measured is not rub else 0.0)
    return {**out, "optimal_replanned_success": run.contact_free_at_end, "optimal_replanned_peak_N": peak}
