"""The main job: bring a case into rub, solve the recovery OCP, export, replay, compare.

1. the high-fidelity simulator brings the rotor into rub as the case says;
2. the OCP is solved on the reduced model from that state (a progress line per
   homotopy stage);
3. a converged solution is exported in the input-trajectory format (CSV, MAT,
   NPZ with units and metadata); an unconverged one is reported and never
   exported;
4. the trajectory is replayed open-loop in the high-fidelity simulator for the
   horizon plus ``replay_extra_s`` with the inputs at zero afterwards, and
   again with the OCP's reduced rotor in the simulator (the share of the
   prediction error that is the rotor reduction's);
5. the paper's strategies run from the same rub state for comparison;
6. a figure and a JSON summary are written.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from relev.model.output import package_version, write_json
from relev.model.progress import log, ticking
from relev.model.rig import Rig
from relev.model.rotor import RotorModel
from relev.model.simulation.assembly import SimModel
from relev.model.simulation.result import SimResult
from relev.model.simulation.rub import Outcome
from relev.model.simulation.runner import SimOptions
from relev.model.simulation.state import SimState
from relev.model.trajectory import InputTrajectory, TrajectoryError
from relev.ocp.case import Case
from relev.ocp.dynamics import OcpModel
from relev.ocp.interrupts import interrupt_guard
from relev.ocp.nlp import RecoveryNlp
from relev.ocp.problem import build_nlp
from relev.ocp.replay import paper_strategies, replay, replay_on_ocp_rotor
from relev.ocp.solver import OcpSolution, SolverOptions, options_for, solve
from relev.ocp.start import OcpSetup, prepare

CONTACT_ON_N = 1.0


class NotConverged(RuntimeError):
    """An OCP that did not converge: reported, never exported."""


class NothingToRecover(RuntimeError):
    """The case's disturbance does not leave the rotor in contact."""


@dataclass
class Recovery:
    """One case's recovery: its setup, NLP and solution, and what was done with it.

    Attributes
    ----------
    solution : OcpSolution
        The last solve: states, contact forces (N) and inputs (A, m) at the
        node times (s after the OCP start), with the homotopy's stages.
    trajectory : InputTrajectory or None
        The exported optimum (:func:`trajectory_of`); None unless converged.
    replay, replay_ocp_rotor : SimResult or None
        The trajectory replayed in the simulator on the FE rotor and on the
        OCP's reduced rotor.
    strategies : dict
        The paper's strategies from the same rub state, by name.
    files : list of str
        The files written for it.
    """

    case: Case
    setup: OcpSetup
    nlp: RecoveryNlp
    solution: OcpSolution
    trajectory: InputTrajectory | None = None
    replay: SimResult | None = None
    replay_ocp_rotor: SimResult | None = None
    """The same replay with the OCP's reduced rotor in the simulator (:func:`replay_on_ocp_rotor`)."""
    strategies: dict[str, SimResult] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    attempts: list[OcpSolution] = field(default_factory=list)
    """Every solve of the NLP, the last being ``solution``."""
    guess_file: str = ""
    """The trajectory the initial guess simulates (a warm start), if any."""

    @property
    def t0(self) -> float:
        return self.setup.t0_s

    def predicted_contact_end_s(self) -> float | None:
        on = np.any(self.solution.lam_n > CONTACT_ON_N, axis=0)
        return float(self.solution.times_s[np.nonzero(on)[0][-1]]) if on.any() else None

    def _heuristic_guess(self) -> str:
        c = self.case
        if c.inputs == "amb":
            return "no inputs"
        return f"both TDBs follow the rotor for {min(c.guess_follow_revolutions, c.horizon_revolutions - 1)} revolutions"

    def summary(self) -> dict[str, Any]:
        """The recovery as ``relev recover`` reports it (``summary.json``).

        Units are in the key names (``_s``, ``_N``, ``_m``, ``_a``): the
        case, the rub force at the start per TDB, the zero-input reference,
        the solve (``ocp``: status, ``success``, stages, residuals, predicted
        peak force), and, for each run done, its outcome (``recovered``,
        ``not-recovered``, ...), peak contact force and time to contact-free.
        """
        c = self.case
        om = self.setup.model
        out: dict[str, Any] = {
            "case": c.name,
            "description": c.description,
            "paper_label": c.paper_label,
            "inputs": c.inputs,
            "rig_hash": self.setup.model.rig.hash,
            "speed_rad_s": c.speed_rad_s,
            "unbalance_per_disk_kg": c.unbalance.mass_per_disk_kg,
            "unbalance_phases_deg": c.unbalance.phases,
            "ocp_start_s": self.t0,
            "horizon_s": c.horizon_s,
            "revolution_s": c.revolution_s,
            "rub_at_start_contact_force_N": _contact_by_tdb(self.setup.rub_state, om.tdb_names),
            "zero_input_reference": _outcome(self.setup.zero_input_run, self.t0),
            "initial_guess": self.guess_file or self._heuristic_guess(),
            "ocp": {
                **self.solution.summary(),
                "intervals": c.n_intervals,
                "step_s": c.step_s,
                "contact_window": {
                    "revolutions": c.contact_revolutions,
                    "intervals_per_revolution": c.contact_intervals_per_revolution if c.contact_revolutions else None,
                    "free_clearance_margin_m": c.free_clearance_margin_m if c.contact_revolutions else None,
                },
                "terminal_orbit_tolerance_m": c.terminal_orbit_tolerance_m,
                "orbit_hold": {
                    "revolutions": c.orbit_hold_revolutions,
                    "tolerance_m": c.orbit_hold_tolerance_m if c.orbit_hold_revolutions else None,
                },
                "terminal_integral_current_tolerance_a": c.terminal_integral_current_tolerance_a,
                "predicted_integral_current_offset_at_end_a": _by_axis(
                    om, om.integral_current @ (self.solution.x[:, -1] - self.setup.x_orbit_final)
                ),
                "predicted_contact_end_s": self.predicted_contact_end_s(),
                "predicted_peak_contact_force_per_tdb_N": dict(
                    zip(om.tdb_names, (float(v) for v in self.solution.lam_n.max(axis=1)))
                ),
            },
            "files": self.files,
        }
        if self.replay is not None:
            rep = _outcome(self.replay, self.t0)
            rep["stays_contact_free_after_inputs"] = self.replay.contact_free_between(
                self.t0 + c.horizon_s, self.replay.time_s[-1]
            )
            pred_peak = self.solution.predicted_peak_contact_force_N
            pred_end = self.predicted_contact_end_s()
            rep["peak_vs_predicted"] = rep["peak_contact_force_N"] / pred_peak if pred_peak > 0 else None
            at_end = [s for s in self.replay.snapshots if abs(s.t_s - self.t0 - c.horizon_s) < c.step_s]
            if at_end:
                rep["integral_current_offset_at_horizon_end_a"] = _by_axis(
                    om, integral_current_offset(at_end[0], self.setup.orbit_state, om)
                )
            end = rep["time_to_contact_free_s"]
            rep["contact_end_difference_revolutions"] = (
                abs(end - pred_end) / c.revolution_s if (end is not None and pred_end is not None) else None
            )
            rep["agrees_with_prediction"] = bool(
                rep["peak_vs_predicted"] is not None
                and abs(rep["peak_vs_predicted"] - 1.0) <= 0.25
                and rep["contact_end_difference_revolutions"] is not None
                and rep["contact_end_difference_revolutions"] <= 1.0
            )
            out["replay"] = rep
        if self.replay_ocp_rotor is not None:
            red = om.reduced
            out["replay_ocp_rotor"] = {
                **_outcome(self.replay_ocp_rotor, self.t0),
                "rotor_dof": red.n_dof,
                "cutoff_rad_s": red.cutoff_rad_s,
            }
        out["strategies"] = {name: _outcome(r, self.t0) for name, r in self.strategies.items()}
        return out

    def plot(self, path_stem: str | Path, pdf: bool = False) -> list[Path]:
        """The recovery figure (:func:`relev.ocp.recovery_plot.plot_recovery`):
        contact force (kN) and rotor offset from each TDB ring (mm) against
        time after the OCP start (ms), for the prediction and every run.

        Returns
        -------
        list of Path
            ``<path_stem>.png`` (and ``.pdf`` with ``pdf``).
        """
        from relev.ocp.recovery_plot import plot_recovery

        return plot_recovery(self, path_stem, pdf)


def integral_current_offset(state: SimState, orbit: SimState, om: OcpModel) -> np.ndarray:
    """Per AMB axis, the integral action's current (A) in ``state`` less that
    on the contact-free orbit ``orbit``: the wind-up a rub leaves
    (:attr:`relev.ocp.dynamics.OcpModel.integral_current` of the controller states)."""
    dz = np.zeros(om.n_x)
    dz[om.i_ctrl] = (np.asarray(state.ctrl_z) - np.asarray(orbit.ctrl_z)).ravel()
    return om.integral_current @ dz


def _contact_by_tdb(state: SimState, names: list[str]) -> dict[str, float]:
    """The contact force (N) at each TDB in a simulator state."""
    return {n: float(v) for n, v in zip(names, state.lam)}


def _outcome(run: SimResult, t0: float) -> dict[str, Any]:
    return Outcome.of(run, t0).to_dict()


def _by_axis(om: OcpModel, values: np.ndarray) -> dict[str, float]:
    """Per-AMB-axis values keyed by the axis name."""
    return dict(zip(om.axis_names, (float(v) for v in values)))


def check_origin(case: Case, tr: InputTrajectory) -> None:
    """Refuse a trajectory that does not start where the case's OCP starts.

    Raises
    ------
    relev.model.trajectory.TrajectoryError
        Its metadata ``time_origin_s`` (s) is more than half a simulator step
        from :attr:`relev.ocp.case.Case.ocp_start_s`.
    """
    origin = float(tr.metadata.get("time_origin_s", 0.0))
    if abs(origin - case.ocp_start_s) > 0.5 * SimOptions().step_s:
        raise TrajectoryError(
            f"{tr.source or 'the trajectory'}: metadata 'time_origin_s' is {origin:g} s, "
            f"but case {case.name}'s OCP starts at {case.ocp_start_s:g} s"
        )


def solve_case(
    case: Case, rig: Rig, rotor: RotorModel, sm: SimModel, progress: bool = True, guess: InputTrajectory | None = None
) -> Recovery:
    """Bring the case into rub and solve its OCP. With ``guess`` (a
    trajectory solved before, for this case's start) the initial guess is
    its simulation and the homotopy is warm-started (:func:`relev.ocp.solver.solve`)."""
    if guess is not None:
        check_origin(case, guess)
    if progress:
        how = f"{case.disturbance.force_n:g} N on {case.disturbance.station}"
        log(f"recover {case.name}: bringing the rotor into rub ({how})")
    su = prepare(case, rig, rotor, sm, guess_inputs=None if guess is None else guess.to_table())
    if su.nothing_to_recover:
        raise NothingToRecover(
            f"case {case.name}: after the disturbance the rotor is contact-free by itself "
            f"(no contact at t = {su.t0_s:g} s nor in the {case.horizon_s * 1e3:.0f} ms after): nothing to recover"
        )
    return solve_setup(su, progress, guess=guess)


def solve_setup(
    su: OcpSetup, progress: bool = True, attempts: list[SolverOptions] | None = None, guess: InputTrajectory | None = None
) -> Recovery:
    """Build the case's NLP from a prepared setup once and solve it: with the
    case's solver options, or with each of ``attempts`` in turn until one
    converges (the recovery then holds the last solution); warm-started
    when the setup's guess is the simulation of ``guess``, a solved trajectory.

    Parameters
    ----------
    su
        The setup (:func:`relev.ocp.start.prepare`).
    progress
        A progress line per homotopy stage on stderr.
    attempts
        Solver options to try in turn (default: :func:`relev.ocp.solver.options_for` the case).
    guess
        The trajectory the setup's guess simulates (:func:`relev.ocp.start.prepare`
        with its ``to_table()``): the homotopy starts warm
        (:func:`relev.ocp.solver.solve`), and the summary names it.

    Returns
    -------
    Recovery
        The setup, the NLP and the solution (``solution.success``: converged
        at every stage, complementary within 1 N / 10 nm); nothing exported
        or replayed yet.
    """
    case = su.case
    solutions = []
    # the NLP's construction runs long stretches of compiled code, as the solve does
    with interrupt_guard():
        with ticking(f"recover {case.name}: building the NLP", enabled=progress):
            nlp = build_nlp(case, su.model, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
        z0 = initial_guess(nlp, su)
        for options in attempts or [options_for(case, progress)]:
            solutions.append(solve(nlp, z0, options, guess is not None))
            if solutions[-1].success:
                break
    rec = Recovery(case, su, nlp, solutions[-1], attempts=solutions)
    if guess is not None:
        rec.guess_file = guess.source or "a trajectory in memory"
    return rec


def initial_guess(nlp: RecoveryNlp, su: OcpSetup) -> np.ndarray:
    """The scaled NLP start from the simulated guess, with the inputs the
    case does not use set to zero, and no contact force after the contact
    window (the bounds allow none there)."""
    u = su.u_guess.copy()
    if su.case.inputs == "tdb":
        u[:4] = 0.0
    if su.case.inputs == "amb":
        u[4:] = 0.0
    lam = su.lam_guess_n.copy()
    if su.case.contact_revolutions > 0:
        lam[:, su.case.fine_intervals :] = 0.0
    return nlp.scaled_guess(su.x_guess, lam, u)


def trajectory_of(rec: Recovery) -> InputTrajectory:
    """The optimal inputs in the trajectory format; refuses an unconverged solve.

    The metadata name the case, the solver's status and residuals, the start
    (``time_origin_s``) and the unbalance.

    Returns
    -------
    InputTrajectory
        The AMB currents (A) and piston demands (m) at the node times (s
        after ``time_origin_s``, the OCP start), with the predicted contact
        force (N) and rotor radius (m) at each TDB as extra channels.

    Raises
    ------
    NotConverged
        The solve did not converge.
    """
    sol = rec.solution
    if not sol.success:
        raise NotConverged(
            f"OCP for case {rec.case.name} did not converge ({sol.status}; complementarity "
            f"{sol.complementarity_residual_N:.3g} N / {sol.complementarity_residual_m:.3g} m): not exported"
        )
    om = rec.setup.model
    extra = {}
    for j, name in enumerate(om.tdb_names):
        extra[f"predicted_tdb_{name}_contact_force_N"] = (sol.lam_n[j], "N")
        extra[f"predicted_tdb_{name}_rotor_radius_m"] = (np.hypot(*(om.tdb_rotor[2 * j : 2 * j + 2] @ sol.x)), "m")
    meta = {
        "case": rec.case.name,
        "solver_status": sol.status,
        "solver": "ipopt/mumps, Scholtes homotopy",
        "complementarity_residual_N": sol.complementarity_residual_N,
        "complementarity_residual_m": sol.complementarity_residual_m,
        "time_origin_s": rec.t0,
        "speed_rad_s": rec.case.speed_rad_s,
        "unbalance_mass_kg": rec.case.unbalance.mass_per_disk_kg,
        "unbalance_disks": rec.case.unbalance.label,
        "unbalance_phases_deg": list(rec.case.unbalance.phases_deg),
        "rub_tdb": rec.setup.first_tdb,
        "relev_version": package_version(),
        "inputs": rec.case.inputs,
    }
    return InputTrajectory(sol.times_s, sol.u[:4].T.copy(), sol.u[4:].T.copy(), meta, extra)


def recover(
    case: Case,
    rig: Rig,
    rotor: RotorModel,
    sm: SimModel,
    out_dir: Path,
    pdf: bool = False,
    progress: bool = True,
    guess: InputTrajectory | None = None,
    formats: tuple[str, ...] = ("csv", "mat", "npz"),
) -> Recovery:
    """The whole main job for one case; writes into ``out_dir/<case>``, the
    trajectory in each of ``formats``."""
    rec = solve_case(case, rig, rotor, sm, progress, guess)
    out = Path(out_dir) / case.name
    out.mkdir(parents=True, exist_ok=True)
    # the folder is this run's: an earlier run's trajectory must not read as this one's
    for stale in out.glob("optimal_inputs.*"):
        stale.unlink()
    if rec.solution.success:
        rec.trajectory = trajectory_of(rec)
        rec.files += [str(p) for p in rec.trajectory.write(out / "optimal_inputs", rig, formats)]
        if progress:
            log(f"recover {case.name}: replaying the optimal inputs in the high-fidelity simulator")
        rec.replay = replay(rec, sm, rec.trajectory, progress)
        rec.replay_ocp_rotor = replay_on_ocp_rotor(rec, rec.trajectory)
    elif progress:
        log(f"recover {case.name}: OCP did not converge ({rec.solution.status}); no trajectory exported")
    if progress:
        log(f"recover {case.name}: running the paper's strategies from the same rub state")
    rec.strategies = paper_strategies(rec, rig, rotor, sm)
    rec.files += [str(p) for p in rec.plot(out / "recovery", pdf)]
    summary = rec.summary()
    write_json(out / "summary.json", summary)
    return rec
