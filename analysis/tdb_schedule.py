"""TDB-only recovery schedules: the two families, their start from a rub state, and their inputs.

The paper's TDB strategies follow the rotor from a fixed time and never let
go. Two families ask whether *any* simple use of the TDBs alone frees a
rotor, each within the TDB's radial stroke:

* **follow**: the chosen TDBs follow the rotor (the paper's law) for
  ``hold_revolutions``, then stop (their pistons return to the centre);
* **stroke**: the chosen TDBs' pistons describe a circle of the full radial
  stroke, synchronous with the rotor and ``phase_offset_deg`` ahead of the
  rotor's phase at that TDB (0: the TDB gives way along the rotor's
  direction; 180: it moves into the rotor), for ``hold_revolutions``; the
  radius then shrinks linearly to zero over ``ramp_revolutions`` (a slow
  hand-back of the clearance).

:mod:`relev.analysis.tdb_schedules` runs them from one rub state.

Examples
--------
>>> s = TdbSchedule("stroke", ("B",), hold_revolutions=2, ramp_revolutions=1, phase_offset_deg=90.0)
>>> s.label
'stroke B hold 2 rev ramp 1 rev +90 deg'
>>> s.input_revolutions
3.0
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from relev.model.simulation.assembly import SimModel
from relev.model.simulation.inputs import FollowSchedule, SimSetup, SpeedProfile, TimeTable
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.simulation.state import SimState
from relev.model.unbalance import Unbalance

SCHEDULE_KINDS = ("follow", "stroke")
PHASE_SAMPLES_REVOLUTIONS = 10
TABLE_POINTS_PER_REVOLUTION = 96
"""Samples per revolution of a stroke schedule's demand table (linearly
interpolated by the simulator: 0.05 % radius error on the circle)."""


@dataclass(frozen=True)
class ScheduleStart:
    """What a schedule needs of where it starts: the running speed, the start
    time, the rotor's phase at each TDB (:func:`rub_phases`), the stroke, and
    the simulator model's piston axes (unit vectors in (x, y) as rows,
    :attr:`relev.model.simulation.assembly.SimModel.axis_tdb`) and TDB order."""

    speed_rad_s: float
    t0_s: float
    phases_rad: dict[str, float]
    stroke_m: float
    axes: np.ndarray
    tdb_names: list[str]

    @property
    def revolution_s(self) -> float:
        return 2 * np.pi / self.speed_rad_s


@dataclass(frozen=True)
class TdbSchedule:
    """One TDB-only schedule; times in revolutions of the running speed from the start."""

    kind: str
    tdbs: tuple[str, ...]
    hold_revolutions: float
    ramp_revolutions: float = 0.0
    phase_offset_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in SCHEDULE_KINDS:
            raise ValueError(f"unknown schedule kind {self.kind!r}; expected one of {', '.join(SCHEDULE_KINDS)}")
        if self.kind == "follow" and self.ramp_revolutions:
            raise ValueError("a follow schedule has no ramp")

    @property
    def input_revolutions(self) -> float:
        """How long the inputs last."""
        return float(self.hold_revolutions + self.ramp_revolutions)

    @property
    def label(self) -> str:
        who = "+".join(self.tdbs)
        if self.kind == "follow":
            return f"follow {who} {self.hold_revolutions:g} rev"
        return (
            f"stroke {who} hold {self.hold_revolutions:g} rev ramp {self.ramp_revolutions:g} rev {self.phase_offset_deg:+g} deg"
        )

    def stroke_demand(self, times_s: np.ndarray, start: ScheduleStart) -> np.ndarray:
        """The stroke schedule's piston demand per axis ``(len(times_s), 2 n_tdb)`` (m) at times
        ``start.t0_s + times_s``: radius ``start.stroke_m`` during the hold, then a linear ramp to zero."""
        rev = start.revolution_s
        hold, ramp = self.hold_revolutions * rev, self.ramp_revolutions * rev
        radius = np.where(times_s < hold, start.stroke_m, 0.0)
        if ramp > 0:
            radius = np.where(times_s >= hold, start.stroke_m * np.clip(1.0 - (times_s - hold) / ramp, 0.0, 1.0), radius)
        out = np.zeros((len(times_s), 2 * len(start.tdb_names)))
        for name in self.tdbs:
            j = 2 * start.tdb_names.index(name)
            angle = start.speed_rad_s * (start.t0_s + times_s) + start.phases_rad[name] + np.deg2rad(self.phase_offset_deg)
            xy = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
            out[:, j : j + 2] = xy @ start.axes.T
        return out

    def inputs(self, start: ScheduleStart) -> tuple[list[FollowSchedule], list[TimeTable]]:
        """The simulator inputs of the schedule started at ``start.t0_s``."""
        rev = start.revolution_s
        if self.kind == "follow":
            return [FollowSchedule(n, start.t0_s, start.t0_s + self.hold_revolutions * rev) for n in self.tdbs], []
        n = int(np.ceil(self.input_revolutions * TABLE_POINTS_PER_REVOLUTION)) + 1
        times = np.linspace(0.0, self.input_revolutions * rev, n)
        return [], [TimeTable(times, None, self.stroke_demand(times, start), offset_s=start.t0_s)]


def schedule_family(
    tdb_names: list[str],
    first_tdb: str,
    follow_revolutions: tuple[float, ...] = (1, 3, 10, 30, 100),
    hold_revolutions: tuple[float, ...] = (3, 10, 30),
    ramp_revolutions: tuple[float, ...] = (0, 10, 50),
    phase_step_deg: float = 15.0,
) -> list[TdbSchedule]:
    """The follow and stroke families, each for ``first_tdb`` alone and for every TDB.

    Parameters
    ----------
    tdb_names, first_tdb
        The rig's TDBs and the one that moves alone (the most loaded).
    follow_revolutions
        How long a follow schedule follows the rotor (revolutions).
    hold_revolutions, ramp_revolutions
        How long a stroke schedule circles at the full stroke, then hands the
        clearance back (revolutions); every combination is run.
    phase_step_deg
        The stroke's phase offsets ahead of the rotor, ``0`` to ``360`` deg in
        this step (listed in ``(-180, 180]``).

    Returns
    -------
    list of TdbSchedule
    """
    who = [(first_tdb,), tuple(tdb_names)]
    out = [TdbSchedule("follow", w, k) for w, k in itertools.product(who, follow_revolutions)]
    phases = np.arange(0.0, 360.0, phase_step_deg)
    out += [
        TdbSchedule("stroke", w, k, m, float(p if p <= 180 else p - 360))
        for w, k, m, p in itertools.product(who, hold_revolutions, ramp_revolutions, phases)
    ]
    return out


def rub_phases(
    sm: SimModel, state: SimState, unbalance: Unbalance, speed_rad_s: float, revolutions: int = PHASE_SAMPLES_REVOLUTIONS
) -> dict[str, float]:
    """The rotor's phase at each TDB relative to ``speed_rad_s * t`` (rad), a
    circular mean over ``revolutions`` of the zero-input continuation of ``state``."""
    run = simulate(
        sm,
        SimSetup(revolutions * 2 * np.pi / speed_rad_s, SpeedProfile.constant(speed_rad_s), unbalance, True),
        SimOptions(progress=False),
        state=state,
    )
    t = run.time_s
    out = {}
    for name in run.tdb_names:
        z = run.channels[f"tdb_{name}_rotor_x_m"] + 1j * run.channels[f"tdb_{name}_rotor_y_m"]
        out[name] = float(np.angle(np.mean(z / np.maximum(np.abs(z), 1e-12) * np.exp(-1j * speed_rad_s * t))))
    return out
