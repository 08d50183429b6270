"""The study sequence: into rub from the contact-free orbit, then judge each run.

Every rub study in relev (scenarios, the co-existence map, sweeps,
robustness, the OCP's start, TDB schedules) starts the same way: the rotor
on its contact-free orbit takes a disturbance and settles; it is then in
persistent rub or not, one TDB takes the larger load, and each strategy run
from that state has recovered or not. This module holds that sequence and the
one definition of *recovered*: no contact at any TDB over the last
:data:`~relev.model.simulation.result.RECOVERED_WINDOW_S` of the run.

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> from relev.model.simulation.inputs import Disturbance, SpeedProfile
>>> from relev.model.unbalance import Unbalance
>>> rig, rotor, sm = load_models()
>>> ub = Unbalance.on_disks(rig, {"disk2": 5e-3})
>>> rub = bring_into_rub(sm, ub, SpeedProfile.constant(900.0), Disturbance("disk2", 50.0, 0.01, 0.01), 0.03)
>>> rub.in_rub, rub.loaded_tdb, Outcome.of(rub.run, 0.0).label
(False, '', 'recovered')
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from relev.model.simulation.assembly import SimModel
from relev.model.simulation.inputs import Disturbance, SimSetup, SpeedProfile
from relev.model.simulation.result import RECOVERED_WINDOW_S, SimResult
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.simulation.state import SimState
from relev.model.unbalance import Unbalance

OUTCOMES = ("recovered", "not-recovered", "amb-contact", "error")


def stop_kind(run: SimResult) -> str:
    """Why a run stopped early: ``amb-contact`` (the rotor reached the AMB
    pole faces) or ``error``; ``""`` for a complete run."""
    if not run.partial:
        return ""
    return "amb-contact" if "AMB" in run.message else "error"


@dataclass
class RubState:
    """The rotor after a disturbance and the settling time that follows it."""

    run: SimResult
    """From the contact-free orbit through the disturbance and the settling."""

    @property
    def state(self) -> SimState:
        return self.run.final_state

    @property
    def t_s(self) -> float:
        return float(self.run.final_state.t_s)

    @property
    def stopped(self) -> str:
        """:func:`stop_kind` of the run into rub."""
        return stop_kind(self.run)

    @property
    def in_rub(self) -> bool:
        """Contact over the last recovered window of the settling: the rotor did not recover by itself."""
        t1 = self.t_s
        return not self.stopped and not self.run.contact_free_between(t1 - RECOVERED_WINDOW_S, t1)

    @property
    def rubbing(self) -> list[str]:
        """The TDBs in contact at the final instant."""
        return [n for n, lam in zip(self.run.tdb_names, self.state.lam) if lam > 0]

    @property
    def loaded_tdb(self) -> str:
        """The TDB that takes the larger mean force over the last window (``""`` out of rub):
        the one the paper's staggered strategies move first."""
        if not self.in_rub:
            return ""
        return self.run.most_loaded_tdb(self.t_s - RECOVERED_WINDOW_S, self.t_s)


def bring_into_rub(
    sm: SimModel,
    unbalance: Unbalance,
    speed: SpeedProfile,
    disturbance: Disturbance,
    settle_s: float,
    options: SimOptions | None = None,
    state: SimState | None = None,
) -> RubState:
    """The disturbance from the contact-free orbit (or from ``state``), then ``settle_s``.

    Parameters
    ----------
    sm
        The simulation model.
    unbalance
        The unbalance masses (kg) at their radius and phases.
    speed
        The speed profile (rad/s).
    disturbance
        The blow: station, force (N), start and duration (s), direction (deg).
    settle_s
        Time (s) after the blow before the state is judged.
    options, state
        Simulator options; a state to start from (default: the contact-free orbit at t = 0).

    Returns
    -------
    RubState
        The run; ``in_rub`` if a TDB is touched over its last 0.5 s.
    """
    end = disturbance.start_s + disturbance.duration_s + settle_s
    t0 = 0.0 if state is None else float(state.t_s)
    setup = SimSetup(end - t0, speed, unbalance, True, [disturbance], start_s=t0)
    return RubState(simulate(sm, setup, options or SimOptions(progress=False), state))


@dataclass(frozen=True)
class Outcome:
    """How a run that started at ``start_s`` ended."""

    label: str
    """One of :data:`OUTCOMES`."""
    peak_contact_force_N: float
    peak_contact_force_per_tdb_N: dict[str, float]
    time_to_contact_free_s: float | None
    """From ``start_s`` to the last contact, for a recovered run."""
    status: str
    message: str
    simulated_s: float

    @property
    def recovered(self) -> bool:
        return self.label == "recovered"

    @classmethod
    def of(cls, run: SimResult, start_s: float) -> Outcome:
        """How ``run``, a strategy started at ``start_s`` (s), ended: its label,
        peak contact force (N) and time from ``start_s`` to the last contact (s)."""
        stopped = stop_kind(run)
        recovered = run.contact_free_at_end
        stats = run.contact_stats
        last = [v["last_contact_s"] for v in stats.values() if v.get("last_contact_s") is not None]
        return cls(
            stopped or ("recovered" if recovered else "not-recovered"),
            run.peak_contact_force_N,
            {n: float(v["peak_contact_force_N"]) for n, v in stats.items()},
            (max(last) - start_s if last else 0.0) if recovered else None,
            run.status,
            run.message,
            run.simulated_time_s,
        )

    def line(self) -> str:
        """The outcome in words: label, run status, peak force and, for a
        recovered run, the time to contact-free."""
        end = "" if self.time_to_contact_free_s is None else f", contact-free after {self.time_to_contact_free_s * 1e3:.1f} ms"
        return f"{self.label} ({self.status}), peak contact force {self.peak_contact_force_N:.0f} N{end}"

    def to_dict(self) -> dict[str, Any]:
        """The outcome as JSON-ready values, units in the key names."""
        return {
            "outcome": self.label,
            "contact_free_at_end": self.recovered,
            "peak_contact_force_N": self.peak_contact_force_N,
            "peak_contact_force_per_tdb_N": dict(self.peak_contact_force_per_tdb_N),
            "time_to_contact_free_s": self.time_to_contact_free_s,
            "status": self.status,
            "simulated_s": self.simulated_s,
        }
