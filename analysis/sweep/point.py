"""One sweep point in the high-fidelity simulator: disturbance, then each strategy.

:func:`evaluate` is a top-level function of plain arguments so that Dask
workers (other processes, other machines) can run it. It never raises: a
point that fails is returned as rows whose ``outcome`` is ``error`` with the
message, so one bad point cannot stop a sweep.

Outcomes per row:

``no-free-orbit``
    the linear orbit already exceeds the clearance: no contact-free start;
``no-rub``
    contact had ended within ``settle_s`` after the disturbance: nothing to recover;
``recovered``
    in persistent rub after the disturbance, and contact-free over the last
    :data:`~relev.model.simulation.result.RECOVERED_WINDOW_S` of the strategy's run;
``not-recovered``
    still in contact at the end of the strategy's run;
``amb-contact``
    the rotor reached the AMB pole faces (the simulator stops there);
``n/a``
    the strategy does not apply here (an optimal trajectory exists only
    for the speed and unbalance of its case);
``error``
    anything else (the message says what).
"""

from __future__ import annotations

import math
import traceback
from dataclasses import dataclass
from typing import Any

import numpy as np

from relev.analysis.coexistence import NO_FREE_ORBIT_FRACTION, linear_tdb_orbit
from relev.analysis.strategies import PAPER_STRATEGIES, run_paper_strategies
from relev.analysis.sweep.spec import RunOptions, SweepPoint
from relev.model.output import portable_path
from relev.model.rig import Rig
from relev.model.simulation.assembly import load_models
from relev.model.simulation.inputs import SimSetup, SpeedProfile, TimeTable
from relev.model.simulation.result import SimResult
from relev.model.simulation.rub import Outcome, bring_into_rub
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.trajectory import InputTrajectory, TrajectoryError
from relev.model.unbalance import Unbalance

SPEED_MATCH_RAD_S = 0.5
MASS_MATCH_KG = 1e-5
PHASE_MATCH_DEG = 0.01


@dataclass(frozen=True)
class OptimalRef:
    """An exported optimal trajectory and the case it was computed for."""

    path: str
    speed_rad_s: float
    mass_kg: float
    disks: str
    phases_deg: tuple[float, ...]

    @classmethod
    def read(cls, path: str, rig: Rig) -> OptimalRef:
        """The trajectory at ``path`` and the case its metadata name (the keys
        :func:`relev.ocp.recover.trajectory_of` writes); a missing or bad key
        is a :class:`~relev.model.trajectory.TrajectoryError` naming it."""
        m = InputTrajectory.read(path, rig).metadata
        key = ""
        try:
            key = "unbalance_disks"
            disks = str(m[key])
            key = "unbalance_phases_deg"
            phases = tuple(float(x) for x in m.get(key, [0.0] * len(disks.split("+"))))
            key = "speed_rad_s"
            speed = float(m[key])
            key = "unbalance_mass_kg"
            mass = float(m[key])
        except KeyError:
            raise TrajectoryError(f"{path}: metadata {key!r} missing: an optimal trajectory names its case") from None
        except (TypeError, ValueError):
            raise TrajectoryError(f"{path}: metadata {key!r} is {m[key]!r}, not a number (or list of numbers)") from None
        for key, values in (("speed_rad_s", (speed,)), ("unbalance_mass_kg", (mass,)), ("unbalance_phases_deg", phases)):
            if not all(math.isfinite(v) for v in values):
                raise TrajectoryError(f"{path}: metadata {key!r} must be finite, got {m.get(key)!r}")
        return cls(path, speed, mass, disks, phases)

    def applies_to(self, p: SweepPoint) -> bool:
        return (
            abs(p.speed_rad_s - self.speed_rad_s) <= SPEED_MATCH_RAD_S
            and abs(p.mass_kg - self.mass_kg) <= MASS_MATCH_KG
            and "+".join(p.disks) == self.disks
            and np.allclose(p.phases_deg, self.phases_deg, atol=PHASE_MATCH_DEG)
        )


def _rows(point: SweepPoint, run: RunOptions, common: dict[str, Any], per: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    base = {
        **point.columns(),
        "strategy": "",
        "disturbance_outcome": "",
        "rub_tdb": "",
        "linear_orbit_m": math.nan,
        "outcome": "",
        "peak_contact_force_N": math.nan,
        "mean_contact_force_N": math.nan,
        "time_to_contact_free_s": math.nan,
        "message": "",
    }
    base.update(common)
    return [{**base, "strategy": s, **per.get(s, {})} for s in run.strategies]


def _outcome(res: SimResult, t_start: float) -> dict[str, Any]:
    """A strategy's row: the shared judgment (:class:`relev.model.simulation.rub.Outcome`) and the mean load."""
    o = Outcome.of(res, t_start)
    if o.label not in ("recovered", "not-recovered"):
        return {"outcome": o.label, "message": o.message}
    w = res.window(t_start, float(res.time_s[-1]))
    forces = np.array([res.channels[f"tdb_{n}_contact_force_N"][w] for n in res.tdb_names])
    ttf = o.time_to_contact_free_s
    return {
        "outcome": o.label,
        "peak_contact_force_N": o.peak_contact_force_N,
        "mean_contact_force_N": float(forces.sum(axis=0).mean()),
        "time_to_contact_free_s": ttf if ttf is not None else math.nan,
    }


def _shifted(tr: InputTrajectory, t_rub: float, revolution_s: float) -> TimeTable:
    """The trajectory moved by whole revolutions to start at ``t_rub``, so its
    phase to the unbalance is the one it was computed for."""
    table = tr.to_table()
    n = round((t_rub - table.offset_s) / revolution_s)
    return TimeTable(table.times_s, table.amb, table.tdb, table.offset_s + n * revolution_s)


Row = dict[str, Any]


def evaluate(point: SweepPoint, run: RunOptions, rig_path: str | None, optimal: tuple[OptimalRef, ...] = ()) -> list[Row]:
    """All the rows of one point (one per strategy of ``run``)."""
    try:
        return _evaluate(point, run, rig_path, optimal)
    except Exception as exc:  # a failed point is data, not a crash
        msg = f"{type(exc).__name__}: {exc}"
        tb = traceback.format_exc(limit=2).strip().splitlines()[-1]
        return _rows(point, run, {"outcome": "error", "disturbance_outcome": "error", "message": f"{msg} ({tb})"}, {})


def _evaluate(point: SweepPoint, run: RunOptions, rig_path: str | None, optimal: tuple[OptimalRef, ...]) -> list[dict[str, Any]]:
    rig, rotor, sm = load_models(rig_path)
    ub = Unbalance.on_disks(rig, {d: point.mass_kg for d in point.disks}, dict(zip(point.disks, point.phases_deg)))
    lin = linear_tdb_orbit(rig, rotor, ub, point.speed_rad_s)
    if lin > NO_FREE_ORBIT_FRACTION * rig.tdb.clearance_m:
        return _rows(point, run, {"disturbance_outcome": "no-free-orbit", "outcome": "no-free-orbit", "linear_orbit_m": lin}, {})
    opt = SimOptions(step_s=run.step_s, energy_audit="off", progress=False)
    speed = SpeedProfile.constant(point.speed_rad_s)
    rub = bring_into_rub(sm, ub, speed, point.disturbance, run.settle_s, opt)
    if rub.stopped:
        stop = {"disturbance_outcome": rub.stopped, "outcome": rub.stopped, "message": rub.run.message}
        return _rows(point, run, {**stop, "linear_orbit_m": lin}, {})
    if not rub.in_rub:
        return _rows(point, run, {"disturbance_outcome": "no-rub", "outcome": "no-rub", "linear_orbit_m": lin}, {})
    t_rub, first = rub.t_s, rub.loaded_tdb
    common = {"disturbance_outcome": "rub", "rub_tdb": first, "linear_orbit_m": lin}
    per: dict[str, dict[str, Any]] = {}
    paper = [n for n in run.strategies if n in PAPER_STRATEGIES]
    runs = run_paper_strategies(sm, rotor, ub, point.speed_rad_s, rub.state, t_rub, run.strategy_s, first, opt, tuple(paper))
    for name in run.strategies:
        if name == "none":
            runs[name] = simulate(sm, SimSetup(run.strategy_s, speed, ub, True), opt, rub.state)
        elif name == "optimal":
            ref = next((o for o in optimal if o.applies_to(point)), None)
            if ref is None:
                per[name] = {"outcome": "n/a", "message": "no optimal trajectory for this speed and unbalance"}
                continue
            table = _shifted(InputTrajectory.read(ref.path, rig), t_rub, 2 * math.pi / point.speed_rad_s)
            runs[name] = simulate(sm, SimSetup(run.strategy_s, speed, ub, True, inputs=[table]), opt, rub.state)
            per[name] = {"message": portable_path(ref.path)}
        per[name] = {**per.get(name, {}), **_outcome(runs[name], t_rub)}
    return _rows(point, run, common, per)
