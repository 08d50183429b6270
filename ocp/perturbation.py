"""The perturbed samples of a robustness study, and the runs every arm shares.

Each sample perturbs what the OCP and the strategies took as known
(:class:`Perturbation`): the unbalance magnitude and phase per disk, the
start within one revolution, the TDB friction, the AMB force coefficient and
the TDB support stiffness. Sample ``k`` of seed ``s`` is drawn from
``numpy.random.default_rng([s, k])``, so it does not depend on how many are
drawn or where they run.

Examples
--------
>>> lo, hi = wilson_interval(180, 200)
>>> round(lo, 3), round(hi, 3)
(0.851, 0.934)
>>> round(keyphasor_start_s(1.3, 1.0, 0.25), 6)
1.5
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from relev.model.rig import Rig
from relev.model.rotor import RotorModel
from relev.model.simulation.assembly import SimModel, build_sim_model
from relev.model.simulation.inputs import SimSetup, SpeedProfile, TimeTable
from relev.model.simulation.result import SimResult
from relev.model.simulation.rub import RubState, bring_into_rub
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.unbalance import Unbalance
from relev.ocp.case import Case

MASS_RANGE = (0.8, 1.2)
PHASE_RANGE_DEG = 30.0
MU_RANGE = (0.1, 0.2)
AMB_FORCE_RANGE = (0.95, 1.05)
TDB_STIFFNESS_RANGE = (0.7, 1.3)
SENSOR_NOISE_M = 1e-6
"""Rms noise on every displacement a sampled strategy reads."""
PERTURBATIONS = ("mass", "phase", "start", "friction", "amb", "stiffness", "noise")
"""The perturbations a study can take alone (``Job.perturbations``)."""
Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # exact ends where rounding would leave 1e-17 on a bound that is 0 or 1
    return (0.0 if successes == 0 else max(0.0, mid - half), 1.0 if successes == n else min(1.0, mid + half))


def success_rates(rows: list[dict[str, Any]], strategies: list[str]) -> dict[str, dict[str, Any]]:
    """Per strategy, over the ``rows`` that ran it: successes, samples, rate,
    its 95 % Wilson interval and the median peak contact force (N)."""
    out = {}
    for s in strategies:
        mine = [r for r in rows if f"{s}_success" in r]
        k = sum(bool(r[f"{s}_success"]) for r in mine)
        lo, hi = wilson_interval(k, len(mine))
        peaks = [r[f"{s}_peak_N"] for r in mine if r[f"{s}_peak_N"] is not None]
        out[s] = {
            "successes": k,
            "samples_in_rub": len(mine),
            "success_rate": k / len(mine) if mine else math.nan,
            "ci95": [lo, hi],
            "median_peak_contact_force_N": float(np.median(peaks)) if peaks else math.nan,
        }
    return out


@dataclass(frozen=True)
class Perturbation:
    index: int
    mass_factors: tuple[float, ...]
    phase_offsets_deg: tuple[float, ...]
    start_shift_s: float
    friction_coefficient: float
    amb_force_factor: float
    tdb_stiffness_factor: float

    @classmethod
    def draw(cls, seed: int, index: int, n_disks: int, revolution_s: float) -> Perturbation:
        rng = np.random.default_rng([seed, index])
        # the later draws extend a sample, they do not change the earlier ones
        return cls(
            index,
            tuple(float(x) for x in rng.uniform(*MASS_RANGE, n_disks)),
            tuple(float(x) for x in rng.uniform(-PHASE_RANGE_DEG, PHASE_RANGE_DEG, n_disks)),
            float(rng.uniform(0.0, revolution_s)),
            float(rng.uniform(*MU_RANGE)),
            float(rng.uniform(*AMB_FORCE_RANGE)),
            float(rng.uniform(*TDB_STIFFNESS_RANGE)),
        )

    def only(self, kinds: tuple[str, ...], rig: Rig) -> Perturbation:
        """This sample with every perturbation not in ``kinds`` (of
        :data:`PERTURBATIONS`) at its nominal value (``rig``'s friction)."""
        n = len(self.mass_factors)
        nominal = {
            "mass": ("mass_factors", (1.0,) * n),
            "phase": ("phase_offsets_deg", (0.0,) * n),
            "start": ("start_shift_s", 0.0),
            "friction": ("friction_coefficient", rig.tdb.friction_coefficient),
            "amb": ("amb_force_factor", 1.0),
            "stiffness": ("tdb_stiffness_factor", 1.0),
        }
        return dataclasses.replace(self, **dict(v for kind, v in nominal.items() if kind not in kinds))

    def plant(self, rig: Rig) -> Rig:
        """``rig`` with this sample's friction, AMB force coefficient and TDB support stiffness."""
        tdb = dataclasses.replace(
            rig.tdb,
            friction_coefficient=self.friction_coefficient,
            support_stiffness_n_m=rig.tdb.support_stiffness_n_m * self.tdb_stiffness_factor,
        )
        amb = dataclasses.replace(rig.amb, force_coefficient_n_m2_a2=rig.amb.force_coefficient_n_m2_a2 * self.amb_force_factor)
        return dataclasses.replace(rig, tdb=tdb, amb=amb)


def keyphasor_start_s(t_request_s: float, t_reference_s: float, revolution_s: float) -> float:
    """The first instant at or after ``t_request_s`` in phase with ``t_reference_s``.

    >>> round(keyphasor_start_s(1.3, 1.0, 0.25), 6)
    1.5
    """
    n = math.ceil((t_request_s - t_reference_s) / revolution_s - 1e-9)
    return t_reference_s + max(n, 0) * revolution_s


def play(
    sm: SimModel, speed: SpeedProfile, ub: Unbalance, table: TimeTable, end_s: float, opt: SimOptions, state: Any
) -> SimResult:
    """Play ``table`` on ``sm`` from ``state`` until ``end_s``."""
    return simulate(sm, SimSetup(end_s - state.t_s, speed, ub, True, inputs=[table]), opt, state)


def perturbed_rub(
    p: Perturbation, case: Case, rig: Rig, rotor: RotorModel, opt: SimOptions
) -> tuple[SimModel, Unbalance, RubState]:
    """The sample's plant, its unbalance, and the case's disturbance on it."""
    sm = build_sim_model(p.plant(rig), rotor)
    nominal = case.unbalance
    ub = Unbalance.on_disks(
        rig,
        {d: m * f for d, m, f in zip(nominal.disks, nominal.masses_kg, p.mass_factors)},
        {d: ph + dph for d, ph, dph in zip(nominal.disks, nominal.phases_deg, p.phase_offsets_deg)},
    )
    speed = SpeedProfile.constant(case.speed_rad_s)
    return sm, ub, bring_into_rub(sm, ub, speed, case.disturbance, case.settle_s, opt)


def keyed_state(sm: SimModel, ub: Unbalance, speed: SpeedProfile, rub: SimResult, keyed: TimeTable, opt: SimOptions) -> SimResult:
    """The plant run on from ``rub`` to the keyphasor instant ``keyed.offset_s``
    (``rub`` itself if it ends there): the state a re-plan measures."""
    if keyed.offset_s <= rub.final_state.t_s + 1e-12:
        return rub
    return simulate(sm, SimSetup(keyed.offset_s - rub.final_state.t_s, speed, ub, True), opt, rub.final_state)
