"""The minimum rub unbalance against each rig parameter the paper does not state.

Each :class:`Variant` changes one unstated parameter of the rig within a range
it justifies, keeping what the paper does state: the loop's ``k_me`` and
``c_me`` at 840 rad/s (the controller is re-designed for every variant that
touches the AMBs, :func:`relev.analysis.amb_design.design_controller`) and the
500 N axis capacity. Every variant is re-checked against the paper's linear
calibration: its first flexural critical (equivalent bearings) and its
three-disk Figure 2 band above the TDB clearance. For each variant the orbit
tool (:func:`relev.analysis.orbit_map.orbit_map`) gives the rub fold (the
minimum rub unbalance) and grazing at each speed; the paper's unbalances can
co-exist with a rub at a speed where fold <= mass <= grazing.

Examples
--------
>>> from relev.model.rig import load_rig
>>> rig = load_rig()
>>> [v.label for v in default_variants(rig) if v.parameter == "friction"]
['mu 0.10', 'mu 0.25']
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from relev.analysis.amb_design import design_controller
from relev.analysis.campbell import campbell
from relev.analysis.orbit_map import orbit_map
from relev.analysis.unbalance_response import bands_above, figure2_cases, unbalance_response
from relev.model.amb import linearisation
from relev.model.controller import bearing_impedance
from relev.model.linear_system import controlled_system, equivalent_bearing_system
from relev.model.orbits.balance import Orbit
from relev.model.orbits.forked import forked_map
from relev.model.output import save_figure
from relev.model.progress import Progress
from relev.model.rig import Rig
from relev.model.rotor import build_rotor
from relev.model.simulation.assembly import build_sim_model

SPEEDS_RAD_S = (750.0, 800.0, 850.0, 900.0, 950.0, 1000.0, 1047.0)
"""From below the first flexural critical to the motor limit."""
SEED_MASSES_KG = (12.5e-3, 15e-3, 20e-3, 25e-3)
"""Masses where each variant's rub branch is seeded by simulation, heaviest first: a rig whose AMBs sit
further inboard meets the AMB stator in a rub at 20 g and more, and its fold lies at 5-8 g."""
PAPER_MASSES_KG = (7.5e-3, 10e-3)
PAPER_SPEED_BAND_RAD_S = (740.0, 940.0)
"""The paper's recovery speed is not stated; it lies in this band (Section 5)."""
CRITICAL_TOLERANCE = 0.03
"""A variant keeps the calibration if its first flexural critical is within 3 % of 840 rad/s ..."""
BAND_TOLERANCE_RAD_S = 40.0
"""... and its three-disk 13.5 g band above the clearance ends within 40 rad/s of the paper's 740 and 940 rad/s
(the base rig's ends are 12 rad/s off)."""


@dataclass(frozen=True)
class Variant:
    """One changed parameter: ``apply`` turns the base rig into the variant."""

    parameter: str
    label: str
    why: str
    apply: Callable[[Rig], Rig] = field(repr=False)
    departs: str = ""
    """The stated number this variant gives up, if any (it then probes a lever, not a plausible rig)."""


def _redesigned(rig: Rig) -> Rig:
    return dataclasses.replace(rig, controller=design_controller(rig))


def _controller(**changes: float) -> Callable[[Rig], Rig]:
    return lambda rig: _redesigned(dataclasses.replace(rig, controller=dataclasses.replace(rig.controller, **changes)))


def _damping(factor: float) -> Callable[[Rig], Rig]:
    """``c_me`` times ``factor``, the loop re-designed to it."""

    def apply(rig: Rig) -> Rig:
        amb = dataclasses.replace(rig.amb, equivalent_damping_n_s_m=rig.amb.equivalent_damping_n_s_m * factor)
        return _redesigned(dataclasses.replace(rig, amb=amb))

    return apply


def _tdb(**changes: float) -> Callable[[Rig], Rig]:
    return lambda rig: dataclasses.replace(rig, tdb=dataclasses.replace(rig.tdb, **changes))


def _bias(factor: float) -> Callable[[Rig], Rig]:
    """Bias current times ``factor`` with the force coefficient scaled to keep the axis capacity."""

    def apply(rig: Rig) -> Rig:
        a = rig.amb
        amb = dataclasses.replace(
            a, bias_current_a=a.bias_current_a * factor, force_coefficient_n_m2_a2=a.force_coefficient_n_m2_a2 / factor**2
        )
        return _redesigned(dataclasses.replace(rig, amb=amb))

    return apply


def _amb_inboard(shift_m: float) -> Callable[[Rig], Rig]:
    """AMB stations and their lamination stacks moved ``shift_m`` towards mid-span (the TDBs stay)."""

    def apply(rig: Rig) -> Rig:
        mid = rig.shaft_length_m / 2

        def moved(z: float) -> float:
            return z + shift_m * np.sign(mid - z)

        amb = dataclasses.replace(
            rig.amb, stations=tuple(dataclasses.replace(s, position_m=moved(s.position_m)) for s in rig.amb.stations)
        )
        lams = tuple(dataclasses.replace(b, position_m=moved(b.position_m)) for b in rig.laminations)
        return dataclasses.replace(rig, amb=amb, laminations=lams)

    return apply


def _outer_disks(offset_m: float) -> Callable[[Rig], Rig]:
    """Disks 1 and 3 at ``offset_m`` either side of mid-span."""

    def apply(rig: Rig) -> Rig:
        mid = rig.shaft_length_m / 2
        disks = list(rig.disks)
        disks[0] = dataclasses.replace(disks[0], position_m=mid - offset_m)
        disks[-1] = dataclasses.replace(disks[-1], position_m=mid + offset_m)
        return dataclasses.replace(rig, disks=tuple(disks))

    return apply


def default_variants(rig: Rig) -> list[Variant]:
    """The study's variants of ``rig`` (see each ``why``)."""
    g, t = rig.controller, rig.tdb
    loop_why = "controller corners the paper does not give, re-designed to k_me and c_me at 840 rad/s"
    return [
        Variant("loop", "lead zero 120 Hz", loop_why, _controller(lead_zero_hz=120.0)),
        Variant("loop", "lead zero 300 Hz", loop_why, _controller(lead_zero_hz=300.0)),
        Variant("loop", "derivative filter 4 kHz", loop_why, _controller(derivative_filter_hz=4000.0)),
        Variant("loop", "integral corner x3", loop_why, _controller(integral_a_m_s=3.0 * g.integral_a_m_s)),
        Variant(
            "loop",
            "c_me x1.5",
            "the damping lever itself: matched at 840 rad/s, the corners above move c_eq by under 5 % up to 1047 rad/s",
            _damping(1.5),
            departs="c_me",
        ),
        Variant(
            "bias",
            "bias x0.8, capacity kept",
            "bias 2.97 A with the force coefficient raised to keep 500 N; the current limit equals the bias in the model",
            _bias(0.8),
        ),
        Variant(
            "spacing",
            "AMB-TDB 75 mm",
            "AMBs 15 mm further inboard: the TDB sleeve and the lamination already abut at 60 mm",
            _amb_inboard(0.015),
        ),
        Variant("spacing", "AMB-TDB 90 mm", "AMBs 30 mm further inboard", _amb_inboard(0.030)),
        Variant(
            "spacing",
            "AMB-TDB 75 mm, disks +-160 mm",
            "the 75 mm spacing with the outer disks moved to bring the first critical back to 840 rad/s",
            lambda r: _outer_disks(0.16)(_amb_inboard(0.015)(r)),
        ),
        Variant(
            "spacing",
            "AMB-TDB 90 mm, disks +-140 mm",
            "the 90 mm spacing with the outer disks moved to bring the first critical back to 840 rad/s",
            lambda r: _outer_disks(0.14)(_amb_inboard(0.030)(r)),
        ),
        Variant("disks", "outer disks +-160 mm", "Figure 1(d) is not available; outer disks 20 mm inboard", _outer_disks(0.16)),
        Variant("disks", "outer disks +-200 mm", "outer disks 20 mm outboard", _outer_disks(0.20)),
        Variant("tdb_mass", "TDB ring 0.25 kg", "a bare ring, light housing", _tdb(moving_mass_kg=0.5 * t.moving_mass_kg)),
        Variant("tdb_mass", "TDB ring 1.0 kg", "a heavier piston housing", _tdb(moving_mass_kg=2.0 * t.moving_mass_kg)),
        Variant("friction", "mu 0.10", "lubricated steel on steel", _tdb(friction_coefficient=0.10)),
        Variant("friction", "mu 0.25", "dry steel on steel, towards its upper range", _tdb(friction_coefficient=0.25)),
    ]


@dataclass
class VariantResult:
    """A variant's calibration check and its fold and grazing per speed."""

    parameter: str
    label: str
    why: str
    first_flexural_rad_s: float
    figure2_band_rad_s: list[tuple[float, float]]
    k_eq_n_m: dict[float, float]
    c_eq_n_s_m: dict[float, float]
    fold_kg: dict[float, float]
    grazing_kg: dict[float, float]
    max_real_part_per_s: float
    """The closed loop's largest eigenvalue real part (1/s) over the speeds; the orbits are skipped unless negative."""
    time_s: float = 0.0

    @property
    def keeps_critical(self) -> bool:
        return abs(self.first_flexural_rad_s / 840.0 - 1.0) <= CRITICAL_TOLERANCE

    @property
    def keeps_figure2(self) -> bool:
        """One band above the clearance, each end within ``BAND_TOLERANCE_RAD_S`` of the paper's 740-940 rad/s."""
        bands = self.figure2_band_rad_s
        return len(bands) == 1 and all(abs(x - y) <= BAND_TOLERANCE_RAD_S for x, y in zip(bands[0], PAPER_SPEED_BAND_RAD_S))

    @property
    def keeps_calibration(self) -> bool:
        return self.keeps_critical and self.keeps_figure2

    departs: str = ""

    def min_fold(self, max_speed_rad_s: float) -> tuple[float, float]:
        """The smallest fold mass (kg) at speeds up to ``max_speed_rad_s``, and its speed."""
        pts = [(m, w) for w, m in self.fold_kg.items() if w <= max_speed_rad_s and np.isfinite(m)]
        return min(pts) if pts else (float("nan"), float("nan"))

    def coexists(self, mass_kg: float) -> list[float]:
        """Speeds where ``mass_kg`` lies between the fold and grazing."""
        return [w for w, f in self.fold_kg.items() if f <= mass_kg <= self.grazing_kg.get(w, float("nan"))]

    def to_dict(self) -> dict[str, Any]:
        fmin, wmin = self.min_fold(max(self.fold_kg, default=0.0))
        return {
            "parameter": self.parameter,
            "label": self.label,
            "why": self.why,
            "first_flexural_rad_s": self.first_flexural_rad_s,
            "keeps_critical": self.keeps_critical,
            "keeps_figure2_band": self.keeps_figure2,
            "keeps_calibration": self.keeps_calibration,
            "departs_from_paper": self.departs,
            "loop_stable": self.max_real_part_per_s < 0.0,
            "max_real_part_per_s": self.max_real_part_per_s,
            "figure2_band_rad_s": self.figure2_band_rad_s,
            "k_eq_n_m": self.k_eq_n_m,
            "c_eq_n_s_m": self.c_eq_n_s_m,
            "fold_kg": self.fold_kg,
            "grazing_kg": self.grazing_kg,
            "min_fold_kg": fmin,
            "min_fold_speed_rad_s": wmin,
            "paper_masses_coexist_at_rad_s": {f"{m * 1e3:g} g": self.coexists(m) for m in PAPER_MASSES_KG},
            "time_s": self.time_s,
        }


def evaluate_variant(
    rig: Rig,
    parameter: str,
    label: str,
    why: str,
    speeds_rad_s: tuple[float, ...],
    harmonics: int,
    start: Orbit | None = None,
) -> tuple[VariantResult, Orbit | None]:
    """Calibration check and orbit map of one rig, and the rub orbit its map started from.

    ``start`` (a rub orbit, typically the base rig's) is tried as the seed first.
    """
    t0 = time.perf_counter()
    rotor = build_rotor(rig)
    res = campbell(equivalent_bearing_system(rotor, rig), rotor.nodes_m, np.linspace(0, 1500, 16))
    flex = [c.speed_rad_s for c in res.critical_speeds if c.kind == "flexural"]
    w2 = np.linspace(600, 1100, 251)
    resp = unbalance_response(rotor, rig, figure2_cases(rig), w2)
    band = bands_above(w2, resp.amplitude_m["disk1-3"]["tdb_A"], rig.tdb.clearance_m)
    ki, kx = linearisation(rig.amb)
    pick = np.array([840.0, 1000.0])
    h = bearing_impedance(rig.amb, rig.controller, pick, ki, kx)
    cl = controlled_system(rotor, rig)
    max_real = max(float(np.linalg.eigvals(cl.A(w)).real.max()) for w in (0.0, *speeds_rad_s))
    seed = None
    if max_real < 0.0:
        sm = build_sim_model(rig, rotor)
        # the folds and grazing only: the rub orbits at the seed masses are not reported
        om = orbit_map(
            sm,
            list(speeds_rad_s),
            list(SEED_MASSES_KG),
            harmonics,
            stability=False,
            progress=False,
            start=start,
            grid_orbits=False,
        )
        folds = {s.speed_rad_s: s.min_rub_mass_kg for s in om.speeds}
        grazes = {s.speed_rad_s: s.grazing_mass_kg for s in om.speeds}
        seed = om.seed_orbit
    else:
        folds = grazes = {float(w): float("nan") for w in speeds_rad_s}
    res = VariantResult(
        parameter,
        label,
        why,
        float(flex[0]) if flex else float("nan"),
        [(float(a), float(b)) for a, b in band],
        {float(w): float(v.real) for w, v in zip(pick, h)},
        {float(w): float(v.imag / w) for w, v in zip(pick, h)},
        folds,
        grazes,
        max_real,
        time.perf_counter() - t0,
    )
    return res, seed


@dataclass
class SensitivityResult:
    """The base rig's fold curve and every variant's."""

    base: VariantResult
    variants: list[VariantResult]
    motor_limit_rad_s: float

    def table(self) -> list[str]:
        """One row per variant: calibration, loop at 1000 rad/s, minimum fold up to the motor limit."""
        rows = [
            "| parameter | variant | 1st flexural (rad/s) | Fig. 2 band (rad/s) | k_eq, c_eq at 1000 rad/s "
            "| min. rub unbalance <= motor limit (g at rad/s) | 7.5 g / 10 g co-exist at |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in [self.base, *self.variants]:
            fmin, wmin = r.min_fold(self.motor_limit_rad_s)
            band = ", ".join(f"{a:.0f}-{b:.0f}" for a, b in r.figure2_band_rad_s) or "none"
            band += "" if r.keeps_figure2 else " (off)"
            co = " / ".join(", ".join(f"{w:.0f}" for w in r.coexists(m)) or "-" for m in PAPER_MASSES_KG)
            stable = "" if r.max_real_part_per_s < 0.0 else " (loop unstable)"
            stable += f" (not the paper's {r.departs})" if r.departs else ""
            rows.append(
                f"| {r.parameter} | {r.label}{stable} | {r.first_flexural_rad_s:.0f}{'' if r.keeps_critical else ' (off)'} "
                f"| {band} | {r.k_eq_n_m[1000.0] / 1e3:.0f} kN/m, {r.c_eq_n_s_m[1000.0]:.0f} N s/m "
                f"| {fmin * 1e3:.1f} at {wmin:.0f} | {co} |"
            )
        return rows

    def to_dict(self) -> dict[str, Any]:
        return {
            "motor_limit_rad_s": self.motor_limit_rad_s,
            "paper_masses_kg": PAPER_MASSES_KG,
            "table": self.table(),
            "base": self.base.to_dict(),
            "variants": [v.to_dict() for v in self.variants],
        }

    def plot(self, path_stem: str | Path, pdf: bool = False) -> list[Path]:
        """The fold against speed for each parameter's variants, with the base rig and the paper's unbalances."""
        import matplotlib.pyplot as plt

        params = list(dict.fromkeys(v.parameter for v in self.variants))
        nrows = min(2, len(params))
        ncols = -(-len(params) // nrows)
        fig, axes = plt.subplots(nrows, ncols, figsize=(11, 6), sharex=True, sharey=True, squeeze=False)
        for ax, p in zip(axes.flat, params):
            for r in [self.base, *[v for v in self.variants if v.parameter == p]]:
                w = np.array(sorted(r.fold_kg))
                plausible = r.keeps_calibration and not r.departs
                style = {"color": "k", "lw": 2} if r is self.base else {"ls": "--" if plausible else ":"}
                ax.plot(w, [r.fold_kg[x] * 1e3 for x in w], marker="o", ms=3, label=r.label, **style)
            for m in PAPER_MASSES_KG:
                ax.axhline(m * 1e3, color="#3182bd", lw=0.8)
                ax.annotate(f"paper {m * 1e3:g} g", (ax.get_xlim()[0], m * 1e3), fontsize=6, va="bottom", color="#3182bd")
            ax.axvspan(*PAPER_SPEED_BAND_RAD_S, color="0.9", zorder=0)
            ax.axvline(self.motor_limit_rad_s, color="0.4", ls="--", lw=0.8)
            ax.set_title(p, fontsize=9)
            ax.legend(fontsize=6)
        for ax in axes.flat[len(params) :]:
            ax.set_visible(False)
        for column in axes.T:
            [ax for ax in column if ax.get_visible()][-1].set_xlabel("rotor speed (rad/s)")
        fig.supylabel("minimum rub unbalance (g per disk at 35 mm)", fontsize=9)
        title = (
            "Rub fold against speed per unstated parameter: base rig in black; dotted: off the 840 rad/s critical, "
            "the Figure 2 band or a stated number; grey: the paper's 740-940 rad/s; dashed line: motor limit"
        )
        fig.suptitle(title, fontsize=9)
        return save_figure(fig, path_stem, pdf)


def sensitivity(
    rig: Rig,
    variants: list[Variant] | None = None,
    speeds_rad_s: tuple[float, ...] = SPEEDS_RAD_S,
    harmonics: int = 5,
    progress: bool = True,
) -> SensitivityResult:
    """The fold curves of ``rig`` and of each of ``variants`` (default :func:`default_variants`)."""
    variants = default_variants(rig) if variants is None else variants
    prog = Progress("sensitivity", len(variants) + 1, "rigs", progress)
    base, seed = evaluate_variant(rig, "base", rig.name, "the rig file", speeds_rad_s, harmonics)
    prog.update(1)

    def one(v: Variant) -> VariantResult:
        res = evaluate_variant(v.apply(rig), v.parameter, v.label, v.why, speeds_rad_s, harmonics, seed)[0]
        res.departs = v.departs
        return res

    # the variants are independent once the base rig's rub orbit is known: one per core
    out = forked_map(one, variants, lambda n: prog.update(n + 1))
    prog.close()
    return SensitivityResult(base, out, rig.max_speed_rad_s)
