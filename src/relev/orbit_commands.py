"""``relev orbits``: synchronous periodic orbits, their folds and stability, and where they co-exist."""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from relev.analysis.orbit_map import orbit_map
from relev.analysis.orbit_sensitivity import PAPER_MASSES_KG, PAPER_SPEED_BAND_RAD_S, default_variants, sensitivity
from relev.analysis.orbit_validation import validate_point
from relev.command import emit, out_dir, strictly_increasing
from relev.model.orbits.balance import OrbitProblem
from relev.model.output import write_json
from relev.model.progress import log
from relev.model.rig import load_rig
from relev.model.simulation.assembly import load_models
from relev.sim_commands import speed_grid

MOTOR_LIMIT_RAD_S = 1047.0
VALIDATION_POINTS = (
    (900.0, 8e-3, "free"),
    (1000.0, 12e-3, "free"),
    (1150.0, 20e-3, "free"),
    (1100.0, 15e-3, "free"),
    (1170.0, 22e-3, "rub"),
    (1150.0, 23e-3, "rub"),
)


def cmd_orbits(args: argparse.Namespace) -> dict[str, Any]:
    speeds = speed_grid(args.speeds)
    strictly_increasing("--masses-g", args.masses_g)
    _, _, sm = load_models(args.rig)
    o = out_dir(args.out)
    masses = np.array(args.masses_g) * 1e-3
    seed = (args.seed[0], args.seed[1] * 1e-3) if args.seed else None
    t0 = time.perf_counter()
    m = orbit_map(sm, speeds, masses, args.harmonics, stability=not args.no_stability, seed=seed)
    d = m.to_dict()
    d["time_s"] = time.perf_counter() - t0
    marks = [
        (sum(PAPER_SPEED_BAND_RAD_S) / 2, mk, f"paper {mk * 1e3:g} g (speed not stated: 740-940 rad/s)") for mk in PAPER_MASSES_KG
    ]
    d["figures"] = [str(p) for p in m.plot(o / "orbits", args.pdf, marks=marks, motor_limit_rad_s=MOTOR_LIMIT_RAD_S)]
    if args.validate:
        problem = OrbitProblem(sm, m.harmonics, phases_deg=m.phases_deg)
        rows = []
        for w, mk, branch in VALIDATION_POINTS:
            log(f"orbits: validating the {branch} orbit at {w:g} rad/s, {mk * 1e3:g} g against the simulator")
            rows.append(validate_point(problem, w, mk, branch))
        d["validation"] = rows
    write_json(o / "orbits.json", d)
    emit(args.json, d, lambda: "\n".join(d["map"]))
    return d


def cmd_sensitivity(args: argparse.Namespace) -> dict[str, Any]:
    rig = load_rig(args.rig)
    variants = [v for v in default_variants(rig) if not args.only or v.parameter in args.only]
    o = out_dir(args.out)
    t0 = time.perf_counter()
    res = sensitivity(rig, variants, harmonics=args.harmonics)
    d = res.to_dict()
    d["time_s"] = time.perf_counter() - t0
    d["figures"] = [str(p) for p in res.plot(o / "sensitivity", args.pdf)]
    write_json(o / "sensitivity.json", d)
    emit(args.json, d, lambda: "\n".join(d["table"]))
    return d
