"""Exogenous inputs of a simulation: speed, disturbances, AMB and TDB commands.

Everything here is a plain function of time (and of the rotation angle for
synchronous signals), evaluated on the step grid of each chunk. The
idealised TDB follow law (:class:`FollowSchedule`) reads the rotor's true
position at every step in the kernel; sampled feedback on what a rig
measures runs through :mod:`relev.model.simulation.feedback`.

Examples
--------
>>> sp = SpeedProfile.ramp(0.0, 2.0, 740.0, 940.0)
>>> import numpy as np
>>> float(sp.speed(np.array([1.0]))[0])
840.0
>>> round(float(sp.angle(np.array([2.0]))[0]), 1)
1680.0
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from relev.model.simulation.feedback import Sensors, Strategy


@dataclass(frozen=True)
class SpeedProfile:
    """Piecewise-linear spin speed ``Omega(t)``; constant outside the table."""

    times_s: tuple[float, ...]
    speeds_rad_s: tuple[float, ...]

    @classmethod
    def constant(cls, speed_rad_s: float) -> SpeedProfile:
        return cls((0.0,), (float(speed_rad_s),))

    @classmethod
    def ramp(cls, t0: float, t1: float, w0: float, w1: float) -> SpeedProfile:
        return cls((float(t0), float(t1)), (float(w0), float(w1)))

    def speed(self, t: np.ndarray) -> np.ndarray:
        return np.interp(t, self.times_s, self.speeds_rad_s)

    def acceleration(self, t: np.ndarray) -> np.ndarray:
        tt = np.asarray(self.times_s)
        ww = np.asarray(self.speeds_rad_s)
        if len(tt) < 2:
            return np.zeros_like(np.asarray(t, dtype=float))
        slopes = np.diff(ww) / np.diff(tt)
        k = np.searchsorted(tt, t, side="right") - 1
        out = np.where((k >= 0) & (k < len(slopes)), slopes[np.clip(k, 0, len(slopes) - 1)], 0.0)
        return out

    def angle(self, t: np.ndarray) -> np.ndarray:
        """``theta(t) = int_0^t Omega``, exact for the piecewise-linear profile."""
        t = np.asarray(t, dtype=float)
        profile = np.array(sorted(x for x in {0.0, *self.times_s} if x >= 0.0))
        if t.ndim == 1 and len(t) > 1 and t[0] >= profile[-1] and (np.diff(t) > 0.0).all():
            # a step grid after the profile's last knot (every chunk of a run at a constant
            # speed): the knots below are the sorted union of the two, without sorting it
            first = len(profile) - 1 if t[0] == profile[-1] else len(profile)
            knots = np.concatenate([profile, t[len(profile) - first :]])
            return _trapezoid_integral(knots, self.speed(knots))[first:]
        knots = np.unique(np.concatenate([profile, t.ravel()]))
        return np.interp(t, knots, _trapezoid_integral(knots, self.speed(knots)))


def _trapezoid_integral(knots: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The integral of ``w`` from the first knot to each, exact for a ``w`` linear between knots."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(knots))])


@dataclass(frozen=True)
class Disturbance:
    """A force at a station: constant in a fixed direction, or rotating.

    ``direction_deg`` is measured from +x towards +y; a rotating disturbance
    turns with the spin from that phase.
    """

    station: str
    force_n: float
    start_s: float
    duration_s: float
    direction_deg: float = 0.0
    rotating: bool = False

    def force_xy(self, t: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        on = (t >= self.start_s) & (t < self.start_s + self.duration_s)
        if not on.any():
            return np.zeros(len(t)), np.zeros(len(t))
        ang = np.deg2rad(self.direction_deg) + (theta if self.rotating else 0.0)
        mag = np.where(on, self.force_n, 0.0)
        return mag * np.cos(ang), mag * np.sin(ang)


@dataclass(frozen=True)
class FollowSchedule:
    """TDB follow-the-rotor law: piston demand ``gain * r_rotor`` between times.

    The demand is limited to the radial stroke in the kernel.
    """

    tdb: str
    start_s: float
    stop_s: float = float("inf")
    gain: float = 1.0

    def gain_at(self, t: np.ndarray) -> np.ndarray:
        return np.where((t >= self.start_s) & (t < self.stop_s), self.gain, 0.0)


class InputSource(Protocol):
    """Open-loop additions to the AMB current commands and TDB piston demands.

    Each method returns an array of shape ``(len(t), n_axes)`` (currents in A)
    or ``(len(t), 2 * n_tdb)`` (piston demands per control axis in m), or
    ``None`` when the source does not drive that input.
    """

    def amb_current_a(self, t: np.ndarray, theta: np.ndarray) -> np.ndarray | None: ...

    def tdb_demand_m(self, t: np.ndarray, theta: np.ndarray) -> np.ndarray | None: ...


@dataclass(frozen=True)
class TimeTable:
    """Tabulated inputs, linearly interpolated, zero outside their time base.

    ``amb`` is ``(len(times), n_axes)`` additive current (A); ``tdb`` is
    ``(len(times), 2 * n_tdb)`` piston demand per axis (m). Either may be None.
    ``offset_s`` shifts the table in simulation time.
    """

    times_s: np.ndarray
    amb: np.ndarray | None = None
    tdb: np.ndarray | None = None
    offset_s: float = 0.0

    def _interp(self, table: np.ndarray, t: np.ndarray) -> np.ndarray:
        tt = self.times_s + self.offset_s
        out = np.empty((len(t), table.shape[1]))
        for c in range(table.shape[1]):
            out[:, c] = np.interp(t, tt, table[:, c], left=0.0, right=0.0)
        return out

    def amb_current_a(self, t: np.ndarray, theta: np.ndarray) -> np.ndarray | None:
        return None if self.amb is None else self._interp(self.amb, t)

    def tdb_demand_m(self, t: np.ndarray, theta: np.ndarray) -> np.ndarray | None:
        return None if self.tdb is None else self._interp(self.tdb, t)


@dataclass(frozen=True)
class SynchronousCurrent:
    """Additive currents ``Re(c_k e^{j theta})`` per AMB axis between two times.

    ``ramp_s`` blends the signal in and out with a raised cosine so that the
    switching itself is not a disturbance. ``fraction`` records how much of a
    designed compensation these coefficients carry (1 = all of it).
    """

    coefficients_a: tuple[complex, ...]
    start_s: float
    stop_s: float
    ramp_s: float = 0.0
    fraction: float = 1.0

    def _window(self, t: np.ndarray) -> np.ndarray:
        w = ((t >= self.start_s) & (t < self.stop_s)).astype(float)
        if self.ramp_s > 0.0:
            up = np.clip((t - self.start_s) / self.ramp_s, 0.0, 1.0)
            down = np.clip((self.stop_s - t) / self.ramp_s, 0.0, 1.0)
            w = w * 0.5 * (1 - np.cos(np.pi * np.minimum(up, down)))
        return w

    def amb_current_a(self, t: np.ndarray, theta: np.ndarray) -> np.ndarray | None:
        c = np.asarray(self.coefficients_a)
        # the window's own arithmetic only where the stretch overlaps it
        w = self._window(t) if t.max() >= self.start_s and t.min() < self.stop_s else None
        if w is None or not w.any():
            return np.zeros((len(t), len(c)))
        return w[:, None] * np.real(c[None, :] * np.exp(1j * theta)[:, None])

    def tdb_demand_m(self, t: np.ndarray, theta: np.ndarray) -> np.ndarray | None:
        return None


@dataclass
class SimSetup:
    """Everything that drives one simulation run."""

    duration_s: float
    speed: SpeedProfile
    unbalance: object  # model.unbalance.Unbalance
    gravity: bool = True
    disturbances: list[Disturbance] = field(default_factory=list)
    follow: list[FollowSchedule] = field(default_factory=list)
    inputs: list[InputSource] = field(default_factory=list)
    start_s: float = 0.0
    strategies: list[Strategy] = field(default_factory=list)
    """Sampled feedback on the rig's measurements (:mod:`relev.model.simulation.feedback`)."""
    sensors: Sensors = field(default_factory=Sensors)
    """What the strategies' measurements hold, and their noise."""

    def start_speed_and_angle(self) -> tuple[float, float]:
        """The rotor speed (rad/s) and angle (rad) at ``start_s``."""
        t0 = np.array([self.start_s])
        return float(self.speed.speed(t0)[0]), float(self.speed.angle(t0)[0])
