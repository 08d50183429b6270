"""Where contact-free and rub orbits co-exist, from periodic orbits instead of blows.

For each speed of a grid, grazing (the largest mass per disk with a
contact-free orbit) and the synchronous rub branch's fold (the smallest mass
with a rub orbit) are found directly and carried from speed to speed
(:mod:`relev.model.orbits.turning`). Between the two both orbits exist: the
co-existence band that ``relev map`` probes by simulation. The rub branch
comes from one simulated rub (:func:`relev.model.orbits.seed.simulated_orbit`);
each rub orbit on the grid gets its Floquet multipliers, since a
synchronous rub can be unstable and the rotor then rubs quasi-periodically.

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> rig, _, sm = load_models()
>>> m = orbit_map(sm, [1150.0], [20e-3, 23e-3], stability=False, progress=False)
>>> round(m.speeds[0].min_rub_mass_kg * 1e3, 1), m.speeds[0].grazing_mass_kg > 23e-3
(17.2, True)
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from relev.model.orbits.balance import MAP_PHASES_DEG, Orbit, OrbitProblem
from relev.model.orbits.curves import carry, fold_curve, grazing_near, track
from relev.model.orbits.floquet import floquet
from relev.model.orbits.forked import Speculation, forked_map
from relev.model.orbits.seed import simulated_orbit
from relev.model.orbits.turning import TurningPoint, grazing
from relev.model.output import save_figure
from relev.model.progress import Progress
from relev.model.simulation.assembly import SimModel
from relev.model.simulation.inputs import Disturbance

SEED_BLOW = Disturbance("disk2", 600.0, 0.02, 0.1, 90.0)
"""The blow of the seed simulation: ``relev map``'s 600 N for 0.1 s on Disk 2."""
SEED_REVOLUTIONS = 200
SEED_CHECKPOINTS = (60, 80, 100, 120, 140, 160, 180)
"""Revolutions after which the seed's fit is tried before the run goes on to ``SEED_REVOLUTIONS``."""
FLOQUET_SAMPLES = 256
"""Magnus intervals per revolution: the multipliers change by under 0.01 from 256 to 512."""
SEED_CANDIDATES = 32
"""Seed runs tried at most: a failing one costs up to ``SEED_REVOLUTIONS`` revolutions, one that reaches the AMB
stator a few."""


@dataclass
class SpeedLine:
    """The branches at one speed."""

    speed_rad_s: float
    grazing_mass_kg: float
    """The largest mass per disk with a contact-free orbit (nan if none was found)."""
    min_rub_mass_kg: float
    """The rub branch's fold: the smallest mass per disk with a synchronous rub orbit (nan if not found)."""
    rub_orbits: dict[float, Orbit] = field(default_factory=dict)
    """Rub orbits at the grid's masses, keyed by mass (kg)."""
    notes: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "speed_rad_s": self.speed_rad_s,
            "grazing_mass_kg": self.grazing_mass_kg,
            "min_rub_mass_kg": self.min_rub_mass_kg,
            "notes": self.notes,
            "rub_orbits": [o.summary() for o in self.rub_orbits.values()],
        }


@dataclass
class OrbitMap:
    """Branches per speed and the outcome at each grid point."""

    speeds_rad_s: np.ndarray
    masses_kg: np.ndarray
    speeds: list[SpeedLine]
    harmonics: int
    phases_deg: tuple[float, ...]
    seed: dict[str, Any]
    seed_orbit: Orbit | None = None
    """The rub orbit the rub branch started from."""

    def outcome(self, i_mass: int, j_speed: int) -> str:
        """``free`` (contact-free orbit only), ``coexist`` (both), ``rub`` (rub orbit only), ``touch``
        (neither: above grazing and below the rub fold the orbit touches a TDB lightly over part of the
        revolution) or ``unknown``; ``~`` appended when the rub orbit there is unstable (the rub is not
        synchronous)."""
        line, m = self.speeds[j_speed], self.masses_kg[i_mass]
        if np.isnan(line.min_rub_mass_kg) or np.isnan(line.grazing_mass_kg):
            return "unknown"
        if m < line.min_rub_mass_kg:
            return "free" if m <= line.grazing_mass_kg else "touch"
        base = "coexist" if m <= line.grazing_mass_kg else "rub"
        o = line.rub_orbits.get(float(m))
        if o is not None and o.stability is not None and not o.stability["stable"]:
            base += "~"
        return base

    def text(self) -> str:
        codes = {"free": ".", "coexist": "R", "rub": "C", "touch": "t", "unknown": "?"}
        lines = ["mass_g \\ speed " + " ".join(f"{w:5.0f}" for w in self.speeds_rad_s)]
        for i, m in enumerate(self.masses_kg):
            row = []
            for j in range(len(self.speeds_rad_s)):
                o = self.outcome(i, j)
                row.append(codes[o.rstrip("~")] + ("~" if o.endswith("~") else ""))
            lines.append(f"{m * 1e3:6.1f}         " + " ".join(f"{c:>5}" for c in row))
        lines.append(
            ". contact-free orbit only, R both orbits co-exist, C rub orbit only, t a light partial rub "
            "(above grazing, below the rub fold), ~ synchronous rub unstable, ? unknown"
        )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {
            "speeds_rad_s": self.speeds_rad_s,
            "masses_kg": self.masses_kg,
            "harmonics": self.harmonics,
            "unbalance_phases_deg": self.phases_deg,
            "seed": self.seed,
            "map": self.text().splitlines(),
            "min_rub_mass_kg": [s.min_rub_mass_kg for s in self.speeds],
            "grazing_mass_kg": [s.grazing_mass_kg for s in self.speeds],
            "speeds": [s.to_dict() for s in self.speeds],
        }

    def plot(
        self,
        path_stem: str | Path,
        pdf: bool = False,
        marks: list[tuple[float, float, str]] | None = None,
        motor_limit_rad_s: float | None = None,
    ) -> list[Path]:
        """The minimum rub unbalance and the grazing unbalance against speed, with ``marks`` (speed, mass kg, label)."""
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4.2))
        w = self.speeds_rad_s
        lo = np.array([s.min_rub_mass_kg for s in self.speeds]) * 1e3
        hi = np.array([s.grazing_mass_kg for s in self.speeds]) * 1e3
        ax.fill_between(w, lo, hi, where=hi > lo, color="#de2d26", alpha=0.25, label="both orbits co-exist")
        ax.plot(w, lo, "o-", color="#de2d26", label="minimum rub unbalance (rub fold)")
        ax.plot(w, hi, "s-", color="#3182bd", label="largest contact-free unbalance (grazing)")
        for j, line in enumerate(self.speeds):
            for m, o in line.rub_orbits.items():
                if o.stability is not None:
                    ax.plot(w[j], m * 1e3, "x" if not o.stability["stable"] else "+", color="k", ms=6)
        ax.plot([], [], "kx", label="synchronous rub unstable (Floquet)")
        ax.plot([], [], "k+", label="synchronous rub stable")
        if motor_limit_rad_s:
            ax.axvline(motor_limit_rad_s, color="0.4", ls="--", lw=1)
            ax.annotate("motor limit", (motor_limit_rad_s, ax.get_ylim()[1]), fontsize=7, ha="right", va="top", rotation=90)
        for x, y, label in marks or []:
            ax.plot(x, y * 1e3, "k*", ms=9)
            ax.annotate(label, (x, y * 1e3), textcoords="offset points", xytext=(4, 4), fontsize=7)
        ax.set_xlabel("rotor speed (rad/s)")
        ax.set_ylabel("unbalance per disk (g at 35 mm)")
        ax.set_title(f"Synchronous orbits by harmonic balance ({self.harmonics} harmonics)", fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
        return save_figure(fig, path_stem, pdf)


def _rub_orbits(problem: OrbitProblem, heavy: Orbit, fold_kg: float, masses: np.ndarray) -> dict[float, Orbit]:
    """Rub orbits at the grid's masses above the fold, each carried down in mass from the last, heaviest first."""
    orbits: dict[float, Orbit] = {}
    last = heavy
    for m in sorted((float(m) for m in masses if m >= fold_kg), reverse=True):
        o = carry(problem, last, mass_kg=m)
        if not (o.converged and o.in_contact):
            continue
        orbits[m] = last = o
    return orbits


def _floquet(orbit: Orbit) -> dict[str, Any]:
    return floquet(orbit, FLOQUET_SAMPLES)


def _stability(lines: list[SpeedLine], progress: bool) -> None:
    """The Floquet multipliers of every rub orbit on the grid, a few seconds each, on every core."""
    orbits = [o for line in lines for o in line.rub_orbits.values()]
    prog = Progress("Floquet multipliers", len(orbits), "orbits", progress)
    for o, st in zip(orbits, forked_map(_floquet, orbits, lambda n: prog.update(n, ""))):
        o.stability = st
    prog.close()


def _grazing_line(problem: OrbitProblem, speeds: np.ndarray) -> tuple[dict[float, TurningPoint], dict[float, Any]]:
    """Grazing at each speed, carried from the first (the orbits left out, to be sent from another
    process), and the linear parts built on the way (:meth:`OrbitProblem.portable_systems`)."""
    line = track(grazing_near, problem, grazing(problem, float(speeds[0])), speeds)
    light = {w: replace(tp, orbit=None, previous=None) for w, tp in line.items()}
    return light, problem.portable_systems()


def _seed_candidates(speeds: np.ndarray, masses: np.ndarray, count: int = SEED_CANDIDATES) -> list[tuple[float, float]]:
    """Seed points ``(speed, mass)``: the heaviest mass first, each at the speeds from the grid's top down.

    Several are tried because a seed can fail in three ways: a strongly
    quasi-periodic rub gives Newton's method no start, a rub too heavy for
    the rig drives the rotor into the AMB stator and ends the run, and a mass
    below the fold leaves the rotor contact-free.
    """
    step = max(1, len(speeds) // 4)
    picks = [(float(w), float(m)) for m in sorted(masses, reverse=True) for w in sorted(speeds, reverse=True)[::step]]
    return picks[:count]


def _rub_seed(problem: OrbitProblem, candidates: list[tuple[float, float]], start: Orbit | None) -> tuple[Orbit, dict[str, Any]]:
    """The rub orbit the rub branch starts from: ``start`` refined, or else the first of ``candidates``
    (speed, mass) whose simulated rub Newton's method refines; and how it was found."""
    tried = []
    rub0 = None
    if start is not None:
        rub0 = problem.solve(start.speed_rad_s, start.mass_kg, problem.scaled(start.coef))
        w0, m0 = rub0.speed_rad_s, rub0.mass_kg
        tried.append({"speed_rad_s": w0, "mass_kg": m0, "converged": rub0.converged, "from": "the given orbit"})
    if rub0 is None or not (rub0.converged and rub0.in_contact):
        for w0, m0 in candidates:
            rub0 = simulated_orbit(problem, w0, m0, SEED_BLOW, SEED_REVOLUTIONS, checkpoints=SEED_CHECKPOINTS)
            tried.append({"speed_rad_s": w0, "mass_kg": m0, "converged": rub0.converged, "from": "simulation"})
            if rub0.converged and rub0.in_contact:
                break
    return rub0, {"speed_rad_s": w0, "mass_kg": m0, "in_contact": rub0.converged and rub0.in_contact, "tried": tried}


def orbit_map(
    sm: SimModel,
    speeds_rad_s: list[float] | np.ndarray,
    masses_kg: list[float] | np.ndarray,
    harmonics: int = 5,
    phases_deg: tuple[float, ...] = MAP_PHASES_DEG,
    stability: bool = True,
    progress: bool = True,
    seed: tuple[float, float] | None = None,
    start: Orbit | None = None,
    grid_orbits: bool = True,
) -> OrbitMap:
    """Branches at each speed of the grid (see module docstring).

    Parameters
    ----------
    sm
        The simulator's model.
    speeds_rad_s, masses_kg
        The grid: speeds (rad/s) and masses per disk (kg, each disk at ``phases_deg``).
    harmonics
        Harmonics of the running speed kept.
    stability
        Floquet multipliers of each rub orbit on the grid.
    grid_orbits
        Solve the rub orbits at the grid's masses (their forces, radii and
        stability); without them the map has the folds and grazing only,
        which is all the co-existence region needs.
    seed
        (speed, mass) of the simulated rub the rub branch starts from
        (default: the first of up to ``SEED_CANDIDATES`` grid points, heaviest
        first, whose simulated rub Newton's method refines).
    start
        A rub orbit (of this model or of a nearby one, such as a variant's
        base rig) refined at its own speed and mass and tried first as the
        seed: a simulated seed can fail where the rub is quasi-periodic.
    """
    speeds = np.asarray(speeds_rad_s, dtype=float)
    masses = np.asarray(masses_kg, dtype=float)
    problem = OrbitProblem(sm, harmonics, phases_deg=phases_deg)
    # grazing needs no rub orbit: it runs on another core while the seed is simulated, and
    # hands over the linear parts it built at the grid's speeds, which the folds need too
    graze_run = Speculation(_grazing_line, problem, speeds)
    try:
        rub0, seed_info = _rub_seed(problem, [seed] if seed else _seed_candidates(speeds, masses), start)
    except BaseException:
        graze_run.cancel()
        raise
    # two steps per speed: its fold, then the rub orbits on the grid
    prog = Progress("orbit map", 2 * len(speeds), "steps", progress)
    grazes, systems = graze_run.result()
    problem.adopt_systems(systems)
    searched: list[float] = []

    def fold_done(w: float) -> None:
        searched.append(w)
        prog.update(len(searched), f"fold at {w:g} rad/s")

    folds, heavy = fold_curve(problem, rub0, speeds, fold_done, every_speed=grid_orbits) if seed_info["in_contact"] else ({}, {})
    lines: list[SpeedLine] = []
    for j, w in enumerate(map(float, speeds)):
        graze = grazes.get(w)
        fold = folds.get(w)
        notes = [tp.note for tp in (graze, fold) if tp is not None and tp.note]
        if fold is None:
            notes.append("no rub orbit reached at this speed")
        fold_kg = fold.mass_kg if fold is not None and fold.converged else float("nan")
        solve = grid_orbits and w in heavy and np.isfinite(fold_kg)
        orbits = _rub_orbits(problem, heavy[w], fold_kg, masses) if solve else {}
        graze_kg = graze.mass_kg if graze is not None and graze.converged else float("nan")
        lines.append(SpeedLine(w, graze_kg, fold_kg, orbits, "; ".join(notes)))
        prog.update(len(speeds) + j + 1, f"orbits at {w:g} rad/s")
    prog.close()
    if stability:
        _stability(lines, progress)
    return OrbitMap(speeds, masses, lines, harmonics, tuple(phases_deg), seed_info, rub0 if seed_info["in_contact"] else None)
