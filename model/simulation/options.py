"""Numerical options of the high-fidelity simulator.

Examples
--------
>>> opts = SimOptions(step_s=5e-6, record_every=10).with_steps(2e-5)
>>> opts.free_ratio(), opts.record_every
(4, 12)
>>> opts = SimOptions.adaptive()
>>> opts.step_s, opts.free_step_s, opts.rub_step_s, opts.record_every
(5e-06, 4e-05, 1.5e-05, 24)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

ENERGY_AUDITS = ("full", "sampled", "off")
ADAPTIVE_ENERGY_AUDIT = "sampled"
"""The energy audit of :meth:`SimOptions.adaptive` and of ``relev simulate``."""


@dataclass(frozen=True)
class SimOptions:
    """Numerical options of the simulator.

    Attributes
    ----------
    step_s
        Newmark step. The convergence study (``benchmarks/``, tests) shows the
        accuracy it gives.
    record_every
        Steps between recorded samples.
    contact_form
        ``"standard"`` (1 - nu^2, TDB radius) or ``"paper"`` (as printed).
    friction_regularisation_m_s
        Slip speed over which the Coulomb friction sign is smoothed (tanh).
    amb_gap_fraction
        The run stops if an AMB axis displacement exceeds this fraction of the
        AMB clearance (the force law is singular at the pole face).
    energy_audit
        ``"full"``: every step's work terms, dissipation included, summed into
        the run's energy balance; ``"sampled"``: the work of the forces summed,
        and the energy identity of recorded steps checked alone: each one at
        ``step_s`` (contact onsets, impacts, bouncing), one in ten of the free
        and rub steps (the damping's dissipation and the circulatory work are
        evaluated on those steps only, so the run's balance is not formed);
        ``"off"``: neither.
    free_step_s
        Step (s) while every TDB is clear of contact, a whole multiple of
        ``step_s``; ``None`` keeps ``step_s`` throughout. A free step ends
        the stretch as soon as a TDB gap is below ``guard_m`` plus four free
        steps of the rotor's approach speed, so every contact onset, impact
        and rub is stepped at ``step_s``; after ``contact_chunk_s`` of
        ``step_s`` steps without contact that end with every gap above the
        guard, the free step resumes. Samples stay every ``record_every``
        steps of ``step_s``.
    guard_m
        Gap (m) below which ``step_s`` is used.
    contact_chunk_s
        Length (s) of the stretches of ``step_s`` steps between two checks
        for the free step and for the rub step.
    rub_step_s
        Step (s) in a sustained contact, a whole multiple of ``step_s``;
        ``None`` keeps ``step_s``. After a ``contact_chunk_s`` stretch of
        ``step_s`` steps in which every TDB was either in contact at every
        step or clear of contact at every step, with at least one in contact,
        the rub step is taken until a TDB in contact is about to leave it
        (its penetration would be gone within four rub steps at the rotor's
        separation speed) or has left it, or a TDB clear of contact comes
        within ``guard_m`` (as for the free step); then ``step_s`` again.
        Impacts, bouncing and lift-offs are so stepped at ``step_s``, a
        persistent rub at ``rub_step_s``.
    """

    step_s: float = 1.0e-5
    record_every: int = 10
    newton_tol: float = 1e-10
    contact_form: str = "standard"
    friction_regularisation_m_s: float = 1e-3
    speed_tolerance_rad_s: float = 0.5
    chunk_s: float = 0.02
    amb_gap_fraction: float = 0.95
    energy_audit: str = "full"
    progress: bool = True
    progress_label: str = "simulate"
    free_step_s: float | None = None
    guard_m: float = 50e-6
    contact_chunk_s: float = 2e-3
    rub_step_s: float | None = None

    def __post_init__(self) -> None:
        if self.energy_audit not in ENERGY_AUDITS:
            raise ValueError(f"energy_audit must be one of {', '.join(ENERGY_AUDITS)}, not {self.energy_audit!r}")

    @classmethod
    def adaptive(cls, free_step_s: float | None = 4e-5, rub_step_s: float | None = 1.5e-5, **fields: Any) -> SimOptions:
        """The step scheme of ``relev simulate``: 5e-6 s at contact onsets, impacts and
        bouncing, ``rub_step_s`` in a sustained rub, ``free_step_s`` clear of contact
        (None: 5e-6 s there too), samples every 0.1 ms or the whole number of free and
        rub steps above it, the sampled energy audit; ``fields`` set any other option.

        ``benchmarks/simulator_accuracy.py`` measures it against a 2.5e-6 s reference,
        ``benchmarks/simulator.py`` and ``benchmarks/ross_rubbing.py`` its speed.
        """
        fields.setdefault("energy_audit", ADAPTIVE_ENERGY_AUDIT)
        return cls(step_s=5e-6, record_every=20, **fields).with_steps(free_step_s, rub_step_s)

    def with_steps(self, free_step_s: float | None, rub_step_s: float | None = None) -> SimOptions:
        """These options with a free step and a rub step (s; None: ``step_s``),
        the samples every whole number of free and rub steps at or above
        ``record_every``."""
        opts = replace(self, free_step_s=free_step_s, rub_step_s=rub_step_s)
        ratio = math.lcm(*(max(1, round(x / self.step_s)) for x in (free_step_s, rub_step_s) if x is not None))
        return replace(opts, record_every=-(-self.record_every // ratio) * ratio)

    def free_ratio(self) -> int:
        """Free steps per ``step_s`` (1 for a fixed step)."""
        return self._ratio("free_step_s")

    def rub_ratio(self) -> int:
        """Rub steps per ``step_s`` (1 for a fixed step)."""
        return self._ratio("rub_step_s")

    def _ratio(self, name: str) -> int:
        step = getattr(self, name)
        if step is None:
            return 1
        ratio = round(step / self.step_s)
        if ratio < 1 or abs(ratio * self.step_s - step) > 1e-9 * step:
            raise ValueError(f"{name} = {step:g} s is not a whole multiple of step_s = {self.step_s:g} s")
        if self.record_every % ratio:
            raise ValueError(f"record_every = {self.record_every} is not a multiple of {name} / step_s = {ratio}")
        return ratio
