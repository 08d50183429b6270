"""A recovery strategy for an uncertain rig: release the rub, hold, withdraw.

:class:`ReleaseAndHold` is a sampled strategy
(:mod:`relev.model.simulation.feedback`) on what the rig measures:

1. **Balance before the blow.** While the rotor still runs contact-free, the
   TDB-plane probes record its synchronous orbit against the keyphasor's
   phase (:func:`synchronous_phasors`). The AMB currents that cancel that
   orbit at both TDB planes follow from the model's influence coefficients
   (:func:`compensation_from_orbit`, the balancing approach of the paper's
   references [29, 30]), limited to a fraction of the bias current.
2. **Release.** From the request on, the synchronous currents ramp in, and
   each TDB whose rotor is within ``margin_m`` of the ring's clearance
   (probe minus piston) follows the rotor: its piston demand is the probed
   rotor position turned by ``lag_deg`` against the whirl, ramped in over
   ``follow_ramp_s``; the kernel limits it to the stroke. A TDB clear of
   the rotor re-centres over ``recentre_s``.
3. **Hold and withdraw.** Once no TDB has been near for ``hold_s`` (and at
   least three revolutions), the synchronous currents ramp out over
   ``withdraw_s``, so that the rotor is carried back along its contact-free
   orbit to the one of its own unbalance. A TDB that comes near again
   brings the release back. The strategy stops (commands nothing) when the
   currents are out and every TDB is centred: :attr:`ReleaseAndHold.stopped_s`.

Its parameters were chosen on the 22 g case over samples drawn with
:data:`DESIGN_SEED`; the robustness study evaluates it on another seed.

Examples
--------
>>> import numpy as np
>>> t = np.linspace(0.0, 0.1, 1001)
>>> theta = 1170.0 * t
>>> y = 3e-4 * np.cos(theta - 0.5) + 2e-6
>>> p = synchronous_phasors(t, y[:, None], theta)
>>> round(float(abs(p[0])) * 1e6, 3), round(float(np.angle(p[0])), 3)
(300.0, -0.5)
"""

from __future__ import annotations

import math

import numpy as np

from relev.analysis.strategies import cancelling_currents, influence_coefficients
from relev.model.rig import Rig
from relev.model.rotor import Rotor
from relev.model.simulation.feedback import Command, Layout, Measurement
from relev.model.simulation.result import SimResult

DESIGN_SEED = 7
"""Seed of the perturbed samples the strategy's parameters were chosen on."""


def synchronous_phasors(t_s: np.ndarray, signals: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """Phasors ``Y`` with ``signals[:, k] ~ Re(Y[k] e^{j angle}) + mean``, by least squares.

    ``signals`` is ``(len(t_s), n)``; ``angle_rad`` the rotor angle at each
    sample (from the keyphasor).
    """
    basis = np.column_stack([np.cos(angle_rad), np.sin(angle_rad), np.ones_like(t_s)])
    coef, *_ = np.linalg.lstsq(basis, signals, rcond=None)
    return coef[0] - 1j * coef[1]


def compensation_from_orbit(
    rotor: Rotor, rig: Rig, speed_rad_s: float, tdb_phasors_m: np.ndarray, max_current_fraction: float = 0.6
) -> np.ndarray:
    """AMB current phasors (A, per axis) that cancel the measured synchronous
    orbit at the TDB planes (``(x, y)`` per TDB, m) in the linear model,
    scaled down to ``max_current_fraction`` of the bias current if larger."""
    t_i, _, _ = influence_coefficients(rotor, rig, speed_rad_s)
    return cancelling_currents(t_i, tdb_phasors_m, rig, max_current_fraction)[0]


def orbit_before_blow(
    run: SimResult, angle_rad: np.ndarray, t0_s: float, t1_s: float, noise_m: float, rng: np.random.Generator
) -> np.ndarray:
    """The TDB-plane probes' synchronous phasors (m, ``(x, y)`` per TDB) over
    ``[t0_s, t1_s)`` of a contact-free stretch of ``run``, read with
    ``noise_m`` rms of probe noise; ``angle_rad`` is the rotor angle at the
    run's samples."""
    ch = run.channels
    on = (ch["time_s"] >= t0_s) & (ch["time_s"] < t1_s)
    names = [n for n in ch if n.startswith("tdb_") and (n.endswith("_rotor_x_m") or n.endswith("_rotor_y_m"))]
    y = np.column_stack([ch[n][on] for n in names])
    return synchronous_phasors(ch["time_s"][on], y + noise_m * rng.standard_normal(y.shape), angle_rad[on])


class ReleaseAndHold:
    """The strategy of the module docstring.

    Parameters
    ----------
    currents_a
        Synchronous AMB current phasors (A, per axis), e.g. from
        :func:`compensation_from_orbit`.
    request_s
        When the strategy is asked for (s).
    rate_hz
        Update rate.
    margin_m
        A TDB is *near* when the rotor's offset from its ring is within this
        of the clearance.
    lag_deg
        The follow demand's turn against the whirl.
    follow_ramp_s, recentre_s
        How fast a TDB's follow weight rises when near and falls when not.
    currents_ramp_s, hold_s, withdraw_s
        The synchronous currents' ramp in, the contact-free hold before they
        go, and their ramp out.
    """

    def __init__(
        self,
        currents_a: np.ndarray,
        request_s: float,
        rate_hz: float = 20_000.0,
        margin_m: float = 10e-6,
        lag_deg: float = 45.0,
        follow_ramp_s: float = 2e-3,
        recentre_s: float = 0.03,
        currents_ramp_s: float = 0.01,
        hold_s: float = 0.1,
        withdraw_s: float = 0.3,
    ):
        self.currents_a = np.asarray(currents_a, dtype=complex)
        self.request_s, self.rate_hz, self.margin_m = request_s, rate_hz, margin_m
        a = -math.radians(lag_deg)
        self.turn = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        self.follow_ramp_s, self.recentre_s = follow_ramp_s, recentre_s
        self.currents_ramp_s, self.hold_s, self.withdraw_s = currents_ramp_s, hold_s, withdraw_s
        self.stopped_s: float | None = None
        self.phase = "wait"
        """``wait``, ``release``, ``withdraw`` or ``done``."""

    def start(self, layout: Layout) -> None:
        self.n_tdb = len(layout.tdb_names)
        self.axes = layout.piston_axes_xy
        self.near_m = layout.tdb_clearance_m - self.margin_m
        self.dt = 1.0 / self.rate_hz
        self.follow = np.zeros(self.n_tdb)
        self.currents = 0.0
        self.clear_since: float | None = None

    def update(self, m: Measurement) -> Command:
        t = m.t_s
        if self.phase == "wait" and t >= self.request_s:
            self.phase = "release"
        if self.phase in ("wait", "done"):
            return Command()
        rotor = m.tdb_probe_m.reshape(self.n_tdb, 2)
        ring = m.piston_m.reshape(self.n_tdb, 2) @ self.axes
        near = np.hypot(*(rotor - ring).T) > self.near_m
        self.follow = np.where(
            near,
            np.minimum(self.follow + self.dt / self.follow_ramp_s, 1.0),
            np.maximum(self.follow - self.dt / self.recentre_s, 0.0),
        )
        if near.any():
            self.clear_since = None
            self.phase = "release"
        elif self.clear_since is None:
            self.clear_since = t
        if self.phase == "release":
            self.currents = min(1.0, self.currents + self.dt / self.currents_ramp_s)
            if self.clear_since is not None and t - self.clear_since > max(self.hold_s, 3 * m.revolution_s):
                self.phase = "withdraw"
        else:
            self.currents = max(0.0, self.currents - self.dt / self.withdraw_s)
            if self.currents == 0.0 and not self.follow.any():
                self.phase, self.stopped_s = "done", t
        demand = ((self.follow[:, None] * (rotor @ self.turn.T)) @ self.axes.T).ravel()
        phase = m.phase_rad(t + 0.5 * self.dt)
        amb = self.currents * np.real(self.currents_a * np.exp(1j * phase)) if math.isfinite(phase) else None
        return Command(amb_current_a=amb, tdb_demand_m=demand)
