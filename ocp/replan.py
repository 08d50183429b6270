"""Re-planning a recovery from a measured state, on the nominal plan's NLP.

A re-plan measures the plant at an instant in phase with the nominal plan
(a keyphasor trigger) and solves the case's OCP again from there, on the
planner's nominal model (:mod:`relev.ocp.robustness` runs it on perturbed
plants). What keeps it short:

* **One NLP.** The re-plan keeps the nominal plan's scaling and orbit
  targets, so its NLP differs from the nominal one in its bounds only (the
  initial state, and the AMB load the start allows). Its solvers are built
  or loaded once per process and kept
  (:attr:`relev.ocp.solver_options.SolverOptions.keep_solvers`); building its
  NLP's graph takes a fraction of a second.
* **A warm start first.** One solve with the nominal contact sequence
  fixed (:func:`relev.ocp.solver.solve_contact_fixed`), from the nominal
  solution and multipliers in the same scaled variables: only the
  initial-state rows are off, by the measured state's difference. From the
  nominal rub state it converges in 11 iterations. It is capped at
  :attr:`Replanner.warm_max_iter` iterations.
* **Then the cold path.** Where the measured state is far from the nominal
  one, the nominal contact sequence does not fit (from the 22 g rub states
  of the robustness draws, the warm solve did not converge in 60
  iterations); the re-plan then runs the case's full homotopy from the
  tool's own initial guess (:func:`relev.ocp.start.plan_from` without
  guess inputs), on the same NLP. ``docs/solver.md`` gives what it costs.

Examples
--------
>>> in_phase(1.0 + 3 * 0.005, 1.0, 0.005, 1e-5)
True
>>> in_phase(1.0025, 1.0, 0.005, 1e-5)
False
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from relev.model.rig import Rig
from relev.model.rotor import RotorModel
from relev.model.simulation.assembly import SimModel
from relev.model.simulation.inputs import TimeTable
from relev.model.simulation.result import SimResult
from relev.model.simulation.runner import SimOptions
from relev.ocp.case import Case
from relev.ocp.interrupts import interrupt_guard
from relev.ocp.problem import build_nlp
from relev.ocp.recover import Recovery, initial_guess
from relev.ocp.solver import SolverOptions, solve, solve_contact_fixed
from relev.ocp.start import OcpSetup, plan_from

WARM_MAX_ITER = 60
"""A re-plan's warm attempt is given up after this many iterations in a stage."""


def in_phase(t_s: float, t_reference_s: float, revolution_s: float, tolerance_s: float) -> bool:
    """Whether ``t_s`` is a whole number of revolutions from ``t_reference_s`` (within ``tolerance_s``)."""
    turns = (t_s - t_reference_s) / revolution_s
    return abs(turns - round(turns)) * revolution_s <= tolerance_s


@dataclass
class Replanner:
    """Solves a case's recovery again from measured states, on the NLP of a nominal plan.

    Attributes
    ----------
    nominal : Recovery
        A converged recovery of the case (its NLP, scaling, orbit targets and
        multipliers are the re-plans').
    rig, rotor, planner : Rig, RotorModel, SimModel
        The planner's model: the case's nominal unbalance and friction.
    options : SolverOptions
        The re-plans' solver settings; ``keep_solvers`` is set.
    sim_options : SimOptions
        The planner's simulations (the initial guesses).
    """

    nominal: Recovery
    rig: Rig
    rotor: RotorModel
    planner: SimModel
    options: SolverOptions
    sim_options: SimOptions
    warm_max_iter: int = WARM_MAX_ITER
    """The warm attempt's iteration cap per stage."""

    def __post_init__(self) -> None:
        sol = self.nominal.solution
        if not sol.success or sol.lam_g is None or sol.lam_x is None:
            raise ValueError(f"case {self.case.name}: a re-planner needs a converged nominal solution with its multipliers")
        self.options = dataclasses.replace(self.options, keep_solvers=True)

    @property
    def case(self) -> Case:
        return self.nominal.case

    def plan(self, measured: SimResult, inputs: TimeTable) -> Recovery:
        """The recovery from the final state of ``measured``: first warm, then,
        if that does not converge, cold. ``inputs`` (the nominal trajectory
        from that instant) is simulated from the measured state for the warm
        attempt's setup (its NLP needs only the measured state).

        Returns
        -------
        Recovery
            Its ``attempts`` are the warm solve and, if it did not converge,
            the cold one; ``solution`` is the last.

        Raises
        ------
        ValueError
            If the measured state is not in phase with the nominal plan's
            start (within half a simulator step): the orbit targets are the
            nominal plan's.
        RuntimeError
            If the guess's simulation stops early.
        """
        case, nominal = self.case, self.nominal
        t0 = float(measured.final_state.t_s)
        if not in_phase(t0, nominal.t0, case.revolution_s, 0.5 * self.sim_options.step_s + 1e-12):
            raise ValueError(
                f"case {case.name}: a re-plan starts in phase with the nominal plan "
                f"(t = {t0:.6f} s is {((t0 - nominal.t0) / case.revolution_s) % 1:.3f} revolutions off)"
            )
        su = self._setup(measured, inputs)
        attempts = []
        with interrupt_guard():
            nlp = build_nlp(case, su.model, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit, scales=nominal.nlp.scales)
            start = (nominal.solution.lam_g, nominal.solution.lam_x)
            warm = dataclasses.replace(self.options, max_iter=min(self.warm_max_iter, self.options.max_iter))
            # the nominal solution itself, in the same scaled variables (only
            # the initial-state rows are off), with the nominal contact sequence
            attempts.append(solve_contact_fixed(nlp, nominal.solution.z, warm, start))  # type: ignore[arg-type]
            if not attempts[-1].success:
                # the same NLP (its bounds hold the measured state) from the tool's own guess
                su = self._setup(measured, None)
                attempts.append(solve(nlp, initial_guess(nlp, su), self.options))
        return Recovery(case, su, nlp, attempts[-1], attempts=attempts)

    def _setup(self, measured: SimResult, inputs: TimeTable | None) -> OcpSetup:
        su = plan_from(self.case, self.rig, self.rotor, self.planner, measured, self.sim_options, guess_inputs=inputs)
        return dataclasses.replace(su, x_orbit=self.nominal.setup.x_orbit)
