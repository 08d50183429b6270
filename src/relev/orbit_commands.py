"""``relev orbits``: synchronous periodic orbits, their folds and stability, and where they co-exist."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from relev.analysis.orbit_map import SEED_REVOLUTIONS, orbit_map
from relev.analysis.orbit_sensitivity import PAPER_MASSES_KG, PAPER_SPEED_BAND_RAD_S, default_variants, sensitivity
from relev.analysis.orbit_validation import validate_point
from relev.command import emit, out_dir, strictly_increasing
from relev.model.orbits.balance import OrbitProblem
from relev.model.orbits.forked import forked_map
from relev.model.output import write_json
from relev.model.progress import log
from relev.model.rig import load_rig
from relev.model.simulation.assembly import load_models
from relev.sim_commands import speed_grid

MOTOR_LIMIT_RAD_S = 1047.0
VALIDATION_POINTS = (
    (900.0, 8e-3, "free", None),
    (1000.0, 12e-3, "free", None),
    (1150.0, 20e-3, "free", None),
    (1100.0, 15e-3, "free", None),
    (1000.0, 17e-3, "free", None),
    (1170.0, 22e-3, "rub", None),
    (1150.0, 23e-3, "rub", None),
    (1000.0, 20e-3, "rub", None),
    (1160.0, 17.5e-3, "rub", None),
    (760.0, 22.5e-3, "rub", 1150.0),
)
"""(speed rad/s, mass kg, branch, approach speed rad/s or None): contact-free orbits (1000 rad/s, 17 g within 2 %
of grazing), torus- and flip-unstable rubs (1160 rad/s, 17.5 g within 1 % of the fold), and a stable rub below
the critical reached by decelerating from 1150 rad/s."""


def run_orbits(
    rig: str | None,
    out: str | Path,
    *,
    speeds: tuple[float, float, float] | list[float],
    masses_g: list[float],
    harmonics: int = 5,
    stability: bool = True,
    seed: tuple[float, float] | None = None,
    validate: bool = False,
    pdf: bool = False,
    region_only: bool = False,
) -> dict[str, Any]:
    """The orbit map over the speed grid (FROM, TO, STEP rad/s) and masses (g per disk), with the
    figure, and with ``validate`` the validation table (``out/orbits.json``); with ``region_only``
    the folds and grazing alone, without the rub orbits at the grid's masses."""
    grid = speed_grid(speeds)
    strictly_increasing("--masses-g", masses_g)
    _, _, sm = load_models(rig)
    o = out_dir(out)
    t0 = time.perf_counter()
    m = orbit_map(sm, grid, np.array(masses_g) * 1e-3, harmonics, stability=stability, seed=seed, grid_orbits=not region_only)
    d = m.to_dict()
    d["time_s"] = time.perf_counter() - t0
    marks = [
        (sum(PAPER_SPEED_BAND_RAD_S) / 2, mk, f"paper {mk * 1e3:g} g (speed not stated: 740-940 rad/s)") for mk in PAPER_MASSES_KG
    ]
    d["figures"] = [str(p) for p in m.plot(o / "orbits", pdf, marks=marks, motor_limit_rad_s=MOTOR_LIMIT_RAD_S)]
    if validate:
        problem = OrbitProblem(sm, m.harmonics, phases_deg=m.phases_deg)

        def validate(point: tuple[float, float, str, float | None]) -> dict[str, Any]:
            w, mk, branch, approach = point
            log(f"orbits: validating the {branch} orbit at {w:g} rad/s, {mk * 1e3:g} g against the simulator")
            on_grid = [line.rub_orbits.get(mk) for line in m.speeds if line.speed_rad_s == w]
            orbit = on_grid[0] if branch == "rub" and on_grid and on_grid[0] is not None else None
            # a slowly settling stable rub (|mu| near 0.99) needs longer to settle than a free orbit
            revs = 2 * SEED_REVOLUTIONS if approach else SEED_REVOLUTIONS
            return validate_point(problem, w, mk, branch, revs, orbit=orbit, approach_rad_s=approach)

        # each point's simulation and multipliers are independent: one point per core at a time
        d["validation"] = forked_map(validate, VALIDATION_POINTS)
    write_json(o / "orbits.json", d)
    return d


def orbits_text(d: dict[str, Any]) -> str:
    return "\n".join(d["map"])


def cmd_orbits(args: argparse.Namespace) -> dict[str, Any]:
    seed = (args.seed[0], args.seed[1] * 1e-3) if args.seed else None
    d = run_orbits(
        args.rig,
        args.out,
        speeds=args.speeds,
        masses_g=args.masses_g,
        harmonics=args.harmonics,
        stability=not args.no_stability,
        seed=seed,
        validate=args.validate,
        pdf=args.pdf,
        region_only=args.region_only,
    )
    emit(args.json, d, lambda: orbits_text(d))
    return d


def run_sensitivity(
    rig: str | None, out: str | Path, *, only: list[str] | None = None, harmonics: int = 5, pdf: bool = False
) -> dict[str, Any]:
    """The fold curves of the rig and of its variants (``only`` these parameters), with the figure
    (``out/sensitivity.json``)."""
    r = load_rig(rig)
    variants = [v for v in default_variants(r) if not only or v.parameter in only]
    o = out_dir(out)
    t0 = time.perf_counter()
    res = sensitivity(r, variants, harmonics=harmonics)
    d = res.to_dict()
    d["time_s"] = time.perf_counter() - t0
    d["figures"] = [str(p) for p in res.plot(o / "sensitivity", pdf)]
    write_json(o / "sensitivity.json", d)
    return d


def sensitivity_text(d: dict[str, Any]) -> str:
    return "\n".join(d["table"])


def cmd_sensitivity(args: argparse.Namespace) -> dict[str, Any]:
    d = run_sensitivity(args.rig, args.out, only=args.only, harmonics=args.harmonics, pdf=args.pdf)
    emit(args.json, d, lambda: sensitivity_text(d))
    return d
