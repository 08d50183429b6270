"""The paper's strategies and an input plan as sampled strategies on a rig's measurements.

Each class here is a :class:`relev.model.simulation.feedback.Strategy`: it
runs at ``rate_hz`` and reads only a
:class:`~relev.model.simulation.feedback.Measurement`.

* :class:`FollowRotor`: the paper's TDB motion control, the piston demand
  ``gain`` times the rotor displacement that the TDB-plane probes read.
* :class:`SynchronousCompensation`: the paper's synchronous AMB currents,
  their phase taken from the keyphasor.
* :class:`PlanPlayback`: a tabulated input plan (an exported OCP
  trajectory), started at a time or at a keyphasor phase.

:func:`as_sampled` turns the follow laws, synchronous currents and input
tables of a simulation set-up (a scenario, one of the paper's strategies, a
plan's replay) into these, on the same schedules.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> from relev.model.unbalance import Unbalance
>>> from relev.model.simulation.inputs import SimSetup, SpeedProfile
>>> from relev.analysis.strategies import paper_strategy
>>> rig = load_rig(); rotor = build_rotor(rig)
>>> ub = Unbalance.on_disks(rig, {d: 22e-3 for d in ("disk1", "disk2", "disk3")})
>>> follow, inputs = paper_strategy("tdb_staggered_amb_sync", rotor, rig, ub, 1170.0, 1.7, "B")
>>> setup = as_sampled(SimSetup(1.0, SpeedProfile.constant(1170.0), ub, follow=follow, inputs=inputs))
>>> [type(x).__name__ for x in setup.strategies], setup.follow, setup.inputs
(['FollowRotor', 'FollowRotor', 'SynchronousCompensation'], [], [])
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from relev.model.simulation.feedback import Command, Layout, Measurement, Strategy
from relev.model.simulation.inputs import SimSetup, SynchronousCurrent, TimeTable

DEFAULT_RATE_HZ = 20_000.0
"""Update rate of the sampled strategies: a typical AMB controller rate,
five steps of the simulator's default 1e-5 s step."""


class FollowRotor:
    """TDB ``tdb``'s piston demand is ``gain`` times the probed rotor
    displacement at its plane, from ``start_s`` to ``stop_s``.

    The kernel limits the demand to the radial stroke, as for the idealised
    law (:class:`relev.model.simulation.inputs.FollowSchedule`). Needs the
    TDB-plane probes (:attr:`relev.model.simulation.feedback.Sensors.tdb_probes`).
    """

    def __init__(self, tdb: str, start_s: float, stop_s: float = math.inf, gain: float = 1.0, rate_hz: float = DEFAULT_RATE_HZ):
        self.tdb, self.start_s, self.stop_s, self.gain, self.rate_hz = tdb, start_s, stop_s, gain, rate_hz

    def start(self, layout: Layout) -> None:
        if self.tdb not in layout.tdb_names:
            raise ValueError(f"FollowRotor: unknown TDB {self.tdb!r}; the rig has {', '.join(layout.tdb_names)}")
        j = layout.tdb_names.index(self.tdb)
        n = 2 * len(layout.tdb_names)
        # probes (x, y per TDB) to this TDB's piston-axis demands
        self.gain_map = np.zeros((n, n))
        self.gain_map[2 * j : 2 * j + 2, 2 * j : 2 * j + 2] = self.gain * layout.piston_axes_xy
        self.idle = Command(tdb_demand_m=np.zeros(n))

    def update(self, m: Measurement) -> Command:
        if not self.start_s <= m.t_s < self.stop_s:
            return self.idle
        if m.tdb_probe_m is None:
            raise ValueError("FollowRotor needs the TDB-plane probes (Sensors.tdb_probes)")
        return Command(tdb_demand_m=self.gain_map @ m.tdb_probe_m)


class SynchronousCompensation:
    """The currents of a :class:`SynchronousCurrent` at the keyphasor's phase.

    The rotor angle is extrapolated from the last pulse at the last measured
    revolution time and taken at the middle of the hold, so that the held
    value does not lag by half an update. Nothing is applied before the
    keyphasor has timed a revolution.
    """

    def __init__(self, currents: SynchronousCurrent, rate_hz: float = DEFAULT_RATE_HZ):
        self.currents, self.rate_hz = currents, rate_hz

    def start(self, layout: Layout) -> None:
        self.half_period_s = 0.5 / self.rate_hz

    def update(self, m: Measurement) -> Command:
        t = m.t_s + self.half_period_s
        phase = m.phase_rad(t)
        if not math.isfinite(phase):
            return Command()
        return Command(amb_current_a=self.currents.amb_current_a(np.array([t]), np.array([phase]))[0])


class PlanPlayback:
    """A tabulated plan of AMB currents and TDB demands, played from a start.

    ``table`` holds the plan on its own time base. With ``trigger_phase_rad``
    None the plan plays at ``table.offset_s`` like an open-loop input. With
    a phase, the first update at or after ``request_s`` that has a keyphasor
    revolution time schedules the start at the next instant where the
    rotor angle is ``trigger_phase_rad`` (mod 2 pi): the plan is played in
    phase with the rotor it was computed for, from the plan's time 0.
    Values are taken at the middle of each hold.
    """

    def __init__(
        self,
        table: TimeTable,
        trigger_phase_rad: float | None = None,
        request_s: float = 0.0,
        rate_hz: float = DEFAULT_RATE_HZ,
    ):
        self.table, self.trigger_phase_rad, self.request_s, self.rate_hz = table, trigger_phase_rad, request_s, rate_hz
        self.offset_s: float | None = table.offset_s if trigger_phase_rad is None else None

    def start(self, layout: Layout) -> None:
        self.half_period_s = 0.5 / self.rate_hz
        self.n_axes = len(layout.axis_names)
        self.n_tdb_axes = 2 * len(layout.tdb_names)

    def update(self, m: Measurement) -> Command:
        if self.offset_s is None and m.t_s >= self.request_s and math.isfinite(m.revolution_s):
            wait = ((self.trigger_phase_rad - m.phase_rad()) % (2.0 * math.pi)) / (2.0 * math.pi) * m.revolution_s
            self.offset_s = m.t_s + wait
        if self.offset_s is None:
            return Command()
        t = np.array([m.t_s + self.half_period_s - self.offset_s + self.table.offset_s])
        amb = self.table.amb_current_a(t, t)
        tdb = self.table.tdb_demand_m(t, t)
        return Command(None if amb is None else amb[0], None if tdb is None else tdb[0])


def as_sampled(setup: SimSetup, rate_hz: float = DEFAULT_RATE_HZ) -> SimSetup:
    """``setup`` with its follow laws, synchronous currents and input tables
    run as sampled strategies at ``rate_hz``, on the same schedules.

    The kernel's follow law reads the rotor at every step and the open-loop
    inputs are evaluated at every step; here each is read or evaluated once
    an update and held. Other inputs stay as they are.
    """
    strategies: list[Strategy] = [FollowRotor(f.tdb, f.start_s, f.stop_s, f.gain, rate_hz) for f in setup.follow]
    inputs = []
    for src in setup.inputs:
        if isinstance(src, SynchronousCurrent):
            strategies.append(SynchronousCompensation(src, rate_hz))
        elif isinstance(src, TimeTable):
            strategies.append(PlanPlayback(src, rate_hz=rate_hz))
        else:
            inputs.append(src)
    return replace(setup, follow=[], inputs=inputs, strategies=list(setup.strategies) + strategies)
