"""Feedback strategies in the simulator: what a rig measures, what it commands.

A strategy is a sampled controller. At its own rate it is handed a
:class:`Measurement`, which holds only what a rig measures:

* the AMB sensor displacements along each control axis (m),
* the AMB coil control currents (A),
* the rotor displacement at each TDB plane from proximity probes (m), when
  :attr:`Sensors.tdb_probes` says the rig has them,
* the TDB piston positions along each piston axis (m),
* the keyphasor: the time of the last once-per-revolution pulse (s) and the
  interval between the last two pulses (s).

Noise of the stated rms is added to the displacements and currents. Any
other attribute of a measurement raises :class:`UnmeasuredSignal`: a
strategy cannot read the rotor's state. It returns a :class:`Command` (AMB
additive currents per axis, TDB piston demands per piston axis), which is
held until its next update (zero-order hold) and adds to the run's open-loop
inputs. The kernel applies the commands from the step after the sample.

Examples
--------
A strategy that adds 0.1 A to the first AMB axis once the keyphasor has
given a revolution time:

>>> import numpy as np
>>> class Kick:
...     rate_hz = 10_000.0
...     def start(self, layout):
...         self.n = len(layout.axis_names)
...     def update(self, m):
...         on = np.isfinite(m.revolution_s)
...         return Command(amb_current_a=np.r_[0.1 if on else 0.0, np.zeros(self.n - 1)])
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> from relev.model.unbalance import Unbalance
>>> from relev.model.simulation.assembly import build_sim_model
>>> from relev.model.simulation.inputs import SimSetup, SpeedProfile
>>> from relev.model.simulation.runner import SimOptions, simulate
>>> rig = load_rig()
>>> sm = build_sim_model(rig, build_rotor(rig))
>>> ub = Unbalance.on_disks(rig, {"disk2": 1e-3})
>>> res = simulate(sm, SimSetup(0.02, SpeedProfile.constant(900.0), ub, strategies=[Kick()]), SimOptions(progress=False))
>>> float(res.channels["amb_A+45_input_A"][-1])
0.1
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

MEASURED = ("t_s", "amb_sensor_m", "amb_current_a", "tdb_probe_m", "piston_m", "keyphasor_s", "revolution_s")
"""The signals a :class:`Measurement` carries."""


class UnmeasuredSignal(AttributeError):
    """A strategy asked a measurement for something a rig does not measure."""


@dataclass(frozen=True)
class Sensors:
    """What the rig measures for a strategy, and how well.

    Attributes
    ----------
    displacement_noise_m
        Rms of the white noise on every displacement reading (AMB sensors,
        TDB probes, pistons).
    current_noise_a
        Rms of the white noise on the coil-current readings.
    tdb_probes
        Whether the rig has a pair of proximity probes at each TDB plane.
        The paper's follow-the-rotor law needs the rotor there; without
        probes a strategy must estimate it from the AMB sensors.
    seed
        Seed of the noise generator.
    """

    displacement_noise_m: float = 0.0
    current_noise_a: float = 0.0
    tdb_probes: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("displacement_noise_m", "current_noise_a"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.0):
                raise ValueError(f"Sensors.{name} must be finite and >= 0, got {v!r}")


@dataclass(slots=True)
class Measurement:
    """One sample of what the rig measures (see the module docstring).

    Arrays: ``amb_sensor_m`` and ``amb_current_a`` are ``(n_axes,)``;
    ``tdb_probe_m`` is ``(2 n_tdb,)`` as ``(x, y)`` per TDB, or None without
    probes; ``piston_m`` is ``(2 n_tdb,)`` along each TDB's two piston axes.
    ``keyphasor_s`` is NaN until the first pulse, ``revolution_s`` until the second.
    """

    t_s: float
    amb_sensor_m: np.ndarray
    amb_current_a: np.ndarray
    tdb_probe_m: np.ndarray | None
    piston_m: np.ndarray
    keyphasor_s: float
    revolution_s: float

    def __getattr__(self, name: str) -> object:
        raise UnmeasuredSignal(f"a strategy read {name!r}, which a rig does not measure; a measurement has {', '.join(MEASURED)}")

    def phase_rad(self, t_s: float | None = None) -> float:
        """Rotor angle (rad, 0 at a pulse) at ``t_s`` (default: the
        measurement's time), extrapolated from the last pulse at the last
        revolution time; NaN before two pulses."""
        t = self.t_s if t_s is None else t_s
        return 2.0 * math.pi * (t - self.keyphasor_s) / self.revolution_s


@dataclass(frozen=True)
class Command:
    """What a strategy asks for until its next update; None leaves an input alone.

    ``amb_current_a`` is ``(n_axes,)`` additive control current (A);
    ``tdb_demand_m`` is ``(2 n_tdb,)`` piston demand along each TDB's two
    piston axes (m). The kernel limits the piston demand to the radial stroke.
    """

    amb_current_a: np.ndarray | None = None
    tdb_demand_m: np.ndarray | None = None


@dataclass(frozen=True)
class Layout:
    """The static facts of the rig a strategy may know before it runs."""

    axis_names: tuple[str, ...]
    tdb_names: tuple[str, ...]
    piston_axes_xy: np.ndarray
    """``(2, 2)``: row k is the unit vector of piston axis k in (x, y)."""
    tdb_clearance_m: float
    stroke_radial_m: float
    bias_current_a: float
    step_s: float


class Strategy(Protocol):
    """A sampled controller on the rig's measurements (module docstring)."""

    rate_hz: float

    def start(self, layout: Layout) -> None: ...

    def update(self, measurement: Measurement) -> Command: ...


class Keyphasor:
    """Once-per-revolution pulses at rotor angle 0 (mod 2 pi), timed by
    linear interpolation between the steps where the angle crosses.

    The pulses of a stretch of the step grid are found at once
    (:meth:`observe`); a reading (:meth:`read`) sees only those at or
    before its time.
    """

    def __init__(self) -> None:
        self.last_s = float("nan")
        self.previous_s = float("nan")
        self._end: tuple[float, float] | None = None
        self._pending: list[float] = []

    def observe(self, t: np.ndarray, theta: np.ndarray) -> None:
        """Take the next stretch of the step grid ``t`` (s) and the rotor
        angle on it (rad, non-decreasing)."""
        if self._end is not None:
            t = np.r_[self._end[0], t]
            theta = np.r_[self._end[1], theta]
        turns = np.floor(theta / (2.0 * np.pi))
        i = np.nonzero(turns[1:] > turns[:-1])[0]
        frac = (2.0 * np.pi * turns[i + 1] - theta[i]) / (theta[i + 1] - theta[i])
        self._pending += (t[i] + frac * (t[i + 1] - t[i])).tolist()
        self._end = (float(t[-1]), float(theta[-1]))

    def read(self, t_s: float) -> tuple[float, float]:
        """``(last pulse, revolution time)`` in s as seen at ``t_s``."""
        while self._pending and self._pending[0] <= t_s:
            self.previous_s, self.last_s = self.last_s, self._pending.pop(0)
        return self.last_s, self.last_s - self.previous_s


class FeedbackLoop:
    """The strategies of one run: their schedule, readings and held commands.

    ``ymat`` rows ``[0, n_axes)`` are the AMB sensor axes and the next
    ``2 n_tdb`` the rotor at the TDB planes, as in the simulator's model.
    """

    def __init__(self, strategies: list[Strategy], sensors: Sensors, layout: Layout, ymat: np.ndarray):
        self.strategies = list(strategies)
        self.sensors = sensors
        self.layout = layout
        h = layout.step_s
        self.periods = []
        for s in self.strategies:
            rate = float(getattr(s, "rate_hz", float("nan")))
            n = round(1.0 / (rate * h)) if np.isfinite(rate) and rate > 0 else 0
            if n < 1 or abs(n * h * rate - 1.0) > 1e-6:
                raise ValueError(f"{type(s).__name__}.rate_hz = {rate!r}: its period must be a whole number of {h:g} s steps")
            self.periods.append(n)
        self.base = math.gcd(*self.periods)
        na, nt = len(layout.axis_names), len(layout.tdb_names)
        self.n_axes, self.n_tdb = na, nt
        self.rows = np.ascontiguousarray(ymat[: na + 2 * nt])
        # per piston axis <-> (x, y), block-diagonal over the TDBs
        self.to_xy = np.kron(np.eye(nt), layout.piston_axes_xy.T)
        self.to_axes = np.ascontiguousarray(self.to_xy.T)
        self.noisy = sensors.displacement_noise_m > 0 or sensors.current_noise_a > 0
        self.rng = np.random.default_rng(sensors.seed)
        self.keyphasor = Keyphasor()
        # one row per strategy: its AMB currents, then its piston-axis demands
        self.held = np.zeros((len(self.strategies), na + 2 * nt))
        self.amb = np.zeros(na)
        self.tdb_xy = np.zeros(2 * nt)
        for s in self.strategies:
            s.start(layout)

    def steps_to_next(self, done: int) -> int:
        """Steps from step ``done`` of the run to the next update of any strategy."""
        return self.base - done % self.base

    def measure(self, t_s: float, q: np.ndarray, cur: np.ndarray, piston_xy: np.ndarray) -> Measurement:
        """What the rig reads at ``t_s`` from the state ``q``, ``cur``, ``piston_xy``."""
        y = self.rows @ q
        cur = cur.copy()
        piston = self.to_axes @ piston_xy
        if self.noisy:
            sd = self.sensors.displacement_noise_m
            y += sd * self.rng.standard_normal(y.shape[0])
            cur += self.sensors.current_noise_a * self.rng.standard_normal(cur.shape[0])
            piston += sd * self.rng.standard_normal(piston.shape[0])
        na = self.n_axes
        last, rev = self.keyphasor.read(t_s)
        return Measurement(t_s, y[:na], cur, y[na:] if self.sensors.tdb_probes else None, piston, last, rev)

    def update(self, done: int, t_s: float, q: np.ndarray, cur: np.ndarray, piston_xy: np.ndarray) -> None:
        """Ask every strategy due at step ``done`` for its command."""
        due = [k for k, p in enumerate(self.periods) if done % p == 0]
        if not due:
            return
        m = self.measure(t_s, q, cur, piston_xy)
        na = self.n_axes
        for k in due:
            cmd = self.strategies[k].update(m)
            _hold(self.held[k, :na], cmd.amb_current_a, self.strategies[k], "amb_current_a")
            _hold(self.held[k, na:], cmd.tdb_demand_m, self.strategies[k], "tdb_demand_m")
        total = self.held[0] if self.held.shape[0] == 1 else self.held.sum(axis=0)
        if not math.isfinite(total.sum()):
            raise ValueError(f"a strategy returned a non-finite command at t = {t_s:.6f} s")
        self.amb = total[:na].copy()
        self.tdb_xy = self.to_xy @ total[na:]

    def apply(self, u_add: np.ndarray, p_ext: np.ndarray) -> None:
        """Add the held commands to the kernel's input rows (in place)."""
        u_add += self.amb
        p_ext += self.tdb_xy


def _hold(row: np.ndarray, value: np.ndarray | None, strategy: object, field: str) -> None:
    """``row`` (a view into the held commands) takes a strategy's command; None is zero."""
    if value is None:
        row[:] = 0.0
    elif np.shape(value) != row.shape:
        raise ValueError(f"{type(strategy).__name__} returned Command.{field} of shape {np.shape(value)}; expected {row.shape}")
    else:
        row[:] = value
