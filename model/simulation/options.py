"""Numerical options of the high-fidelity simulator.

Examples
--------
>>> opts = SimOptions(step_s=5e-6, record_every=10).with_free_step(2e-5)
>>> opts.free_ratio(), opts.record_every
(4, 12)
"""

from __future__ import annotations

from dataclasses import dataclass, replace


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
        for the free step.
    """

    step_s: float = 1.0e-5
    record_every: int = 10
    newton_tol: float = 1e-10
    contact_form: str = "standard"
    friction_regularisation_m_s: float = 1e-3
    speed_tolerance_rad_s: float = 0.5
    chunk_s: float = 0.02
    amb_gap_fraction: float = 0.95
    energy_audit: bool = True
    progress: bool = True
    progress_label: str = "simulate"
    free_step_s: float | None = None
    guard_m: float = 50e-6
    contact_chunk_s: float = 2e-3

    def with_free_step(self, free_step_s: float | None) -> SimOptions:
        """These options with a free step (s; None: a fixed step), the samples
        every whole number of free steps at or above ``record_every``."""
        if free_step_s is None:
            return self
        ratio = max(1, round(free_step_s / self.step_s))
        return replace(self, free_step_s=free_step_s, record_every=-(-self.record_every // ratio) * ratio)

    def free_ratio(self) -> int:
        """Free steps per ``step_s`` (1 for a fixed step)."""
        if self.free_step_s is None:
            return 1
        ratio = round(self.free_step_s / self.step_s)
        if ratio < 1 or abs(ratio * self.step_s - self.free_step_s) > 1e-9 * self.free_step_s:
            raise ValueError(f"free_step_s = {self.free_step_s:g} s is not a whole multiple of step_s = {self.step_s:g} s")
        if self.record_every % ratio:
            raise ValueError(f"record_every = {self.record_every} is not a multiple of free_step_s / step_s = {ratio}")
        return ratio
