"""A sweep specification (SPEC.toml): which points a sweep runs, and how.

A point is one (speed, unbalance, phases, disturbance) combination.
Every point starts on its contact-free orbit, takes the disturbance, and —
if a persistent rub follows — is handed to each strategy in turn.

The file::

    [sweep]
    name = "atlas"
    [unbalance]                         # the base point (relev.model.excitation)
    disks = ["disk1", "disk2", "disk3"]
    mass_kg = 22e-3                     # optional when the grid gives the masses
    phases_deg = [-10.0, 0.0, 10.0]
    [disturbance]
    station = "disk2"
    force_n = 600.0
    start_s = 0.2
    duration_s = 0.1
    direction_deg = 90.0
    [grid]                              # a full grid over these axes
    speed_rad_s = {start = 850.0, stop = 1420.0, count = 20}   # or a list
    unbalance_mass_kg = [6e-3, 9e-3]    # optional axes, each replacing its base value:
    unbalance_disks = [["disk1", "disk2", "disk3"]]            # sets of disks
    unbalance_phases_deg = [[-10.0, 0.0, 10.0], [0.0, 180.0, 0.0]]
    disturbance_force_n = [400.0, 600.0]    # also disturbance_duration_s, _station, _direction_deg
    [run]
    settle_s = 0.7                      # watched after the disturbance
    strategy_s = 1.0                    # each strategy's run
    step_s = 2e-5
    strategies = ["none", "tdb_together", "tdb_staggered", "tdb_staggered_amb_sync", "optimal"]
    optimal_trajectories = ["results/recovery/m22g/optimal_inputs.npz"]   # from the working directory
    [sample]                            # optional: a seeded sample instead of the grid
    count = 50
    seed = 1

With ``[sample]`` the points are drawn uniformly within the range of each
grid axis (continuous for speed and mass, uniform choice for the others)
from ``numpy.random.default_rng(seed)``, so a SPEC always means the same
points.

Examples
--------
>>> axis = _axis(Table({"s": {"start": 1.0, "stop": 3.0, "count": 3}}, "x.toml"), "s")
>>> axis
[1.0, 2.0, 3.0]
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from relev.model.config import ConfigError, Table, read_toml
from relev.model.excitation import read_disturbance, read_unbalance
from relev.model.rig import Rig
from relev.model.simulation.inputs import Disturbance

STRATEGIES = ("none", "tdb_together", "tdb_staggered", "tdb_staggered_amb_sync", "optimal")
SWEEP_DIR = Path(__file__).resolve().parents[1] / "sweep_specs"


@dataclass(frozen=True)
class SweepPoint:
    """One point of a sweep. ``key`` names it in the results table."""

    index: int
    speed_rad_s: float
    mass_kg: float
    disks: tuple[str, ...]
    phases_deg: tuple[float, ...]
    disturbance_force_n: float
    disturbance_duration_s: float
    disturbance_station: str
    disturbance_direction_deg: float
    disturbance_start_s: float

    @property
    def key(self) -> str:
        d = asdict(self)
        d.pop("index")
        return hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]

    @property
    def disturbance(self) -> Disturbance:
        return Disturbance(
            self.disturbance_station,
            self.disturbance_force_n,
            self.disturbance_start_s,
            self.disturbance_duration_s,
            self.disturbance_direction_deg,
        )

    def columns(self) -> dict[str, Any]:
        return {
            "point_key": self.key,
            "point_index": self.index,
            "speed_rad_s": self.speed_rad_s,
            "mass_kg": self.mass_kg,
            "disks": "+".join(self.disks),
            "phases_deg": phase_label(self.phases_deg),
            "disturbance_force_n": self.disturbance_force_n,
            "disturbance_duration_s": self.disturbance_duration_s,
            "disturbance_station": self.disturbance_station,
            "disturbance_direction_deg": self.disturbance_direction_deg,
        }


@dataclass(frozen=True)
class RunOptions:
    """The SPEC's ``[run]``: settling after the disturbance (s), each
    strategy's run (s), the simulator step (s), the strategies, and the
    optimal trajectory files."""

    settle_s: float
    strategy_s: float
    step_s: float
    strategies: tuple[str, ...]
    optimal_trajectories: tuple[str, ...]


@dataclass(frozen=True)
class SweepSpec:
    """A read SPEC file: its points (speeds in rad/s, masses in kg, forces in
    N, times in s), its run options, and the hash of its text (a stored table
    records it)."""

    name: str
    description: str
    path: str
    points: tuple[SweepPoint, ...]
    run: RunOptions
    text_hash: str

    @property
    def n_rows_per_point(self) -> int:
        return len(self.run.strategies)


def sweep_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == "" and not p.exists():
        return SWEEP_DIR / f"{p}.toml"
    return p


def phase_label(phases_deg: tuple[float, ...]) -> str:
    """Phases per disk as a table cell: ``-10/0/10``."""
    return "/".join(f"{x:g}" for x in phases_deg)


def _lists(t: Table, name: str, kind: type, default: list[list[Any]]) -> list[list[Any]]:
    """A grid axis whose values are lists (disk sets, phase sets)."""
    raw = t.raw(name, default)
    if not isinstance(raw, list) or not raw or not all(isinstance(x, list) and x for x in raw):
        raise t.error(name, "expected a list of non-empty lists")
    for x in raw:
        for v in x:
            ok = isinstance(v, str) if kind is str else isinstance(v, (int, float)) and not isinstance(v, bool)
            if not ok:
                raise t.error(name, f"expected lists of {'strings' if kind is str else 'numbers'}, got {v!r}")
    return [[kind(v) for v in x] for x in raw]


def _axis(t: Table, name: str, kind: type = float) -> list[Any]:
    """A grid axis: a value, a list, or ``{start, stop, count}`` (floats only)."""
    raw = t.raw(name)
    if isinstance(raw, dict):
        if kind is not float:
            raise t.error(name, "a {start, stop, count} range is for numbers only")
        r = Table(raw, t.path, t.key(name))
        a, b, n = r.number("start"), r.number("stop"), r.integer("count", minimum=1)
        r.finish()
        if b < a:
            raise r.error("stop", "must not be below start")
        return [float(x) for x in np.linspace(a, b, n)]
    values = raw if isinstance(raw, list) else [raw]
    if not values:
        raise t.error(name, "must not be empty")
    for v in values:
        ok = isinstance(v, str) if kind is str else isinstance(v, (int, float)) and not isinstance(v, bool)
        if not ok:
            raise t.error(name, f"expected {'strings' if kind is str else 'numbers'}, got {v!r}")
    return [kind(v) for v in values]


def load_spec(name_or_path: str | Path, rig: Rig) -> SweepSpec:
    """Read and check a SPEC file against ``rig``; see the module docstring.

    Parameters
    ----------
    name_or_path
        A shipped SPEC name (``tiny``: ``analysis/sweep_specs/tiny.toml``) or a TOML file.
    rig
        Stations, disks and trajectories are checked against it.

    Returns
    -------
    SweepSpec

    Raises
    ------
    relev.model.config.ConfigError
        A missing file, an unknown or bad key; the message names the file and the key.
    """
    p = sweep_path(name_or_path)
    data = read_toml(p)
    root = Table(data, p)
    s = root.table("sweep")
    name = s.string("name")
    description = s.string("description", "")
    s.finish()

    # the base point, in the shape every input file shares; the grid lists
    # values for some of its keys
    grid_masses = isinstance(data.get("grid"), dict) and "unbalance_mass_kg" in data["grid"]
    ub_table = root.table("unbalance", optional=True)
    if not ub_table.data:
        ub_table = Table({"disks": [d.name for d in rig.disks]}, p, "unbalance")
    ub = read_unbalance(ub_table, rig, mass_optional=grid_masses)
    base = read_disturbance(root.table("disturbance"), rig)
    g = root.table("grid")
    speeds = _axis(g, "speed_rad_s")
    if any(w <= 0 for w in speeds):
        raise g.error("speed_rad_s", "speeds must be positive")
    masses = _axis(g, "unbalance_mass_kg") if g.has("unbalance_mass_kg") else [ub.mass_per_disk_kg]
    if any(m <= 0 for m in masses):
        raise g.error("unbalance_mass_kg", "masses must be positive")
    disk_sets = _lists(g, "unbalance_disks", str, [list(ub.disks)])
    known = {d.name for d in rig.disks}
    for ds in disk_sets:
        for d in ds:
            if d not in known:
                raise g.error("unbalance_disks", f"no disk {d!r} on rig {rig.name} (has {', '.join(sorted(known))})")
    phase_sets = _lists(g, "unbalance_phases_deg", float, [list(ub.phases_deg)])
    for ds in disk_sets:
        for ph in phase_sets:
            if len(ph) != len(ds):
                raise g.error("unbalance_phases_deg", f"gives {len(ph)} phases for a disk set of {len(ds)}")
    forces = _axis(g, "disturbance_force_n") if g.has("disturbance_force_n") else [base.force_n]
    durations = _axis(g, "disturbance_duration_s") if g.has("disturbance_duration_s") else [base.duration_s]
    stations = _axis(g, "disturbance_station", str) if g.has("disturbance_station") else [base.station]
    directions = _axis(g, "disturbance_direction_deg") if g.has("disturbance_direction_deg") else [base.direction_deg]
    g.finish()
    valid_stations = set(rig.station_positions())
    for st in stations:
        if st not in valid_stations:
            raise g.error("disturbance_station", f"no station {st!r} on rig {rig.name}")
    if any(f <= 0 for f in forces):
        raise g.error("disturbance_force_n", "must be positive")
    if any(x <= 0 for x in durations):
        raise g.error("disturbance_duration_s", "must be positive")
    start = base.start_s

    r = root.table("run")
    strategies = tuple(r.strings("strategies", list(STRATEGIES)))
    for st in strategies:
        if st not in STRATEGIES:
            raise r.error("strategies", f"unknown strategy {st!r}; expected some of {', '.join(STRATEGIES)}")
    if len(set(strategies)) != len(strategies):
        raise r.error("strategies", "lists a strategy twice")
    traj = []
    for t in r.strings("optimal_trajectories", []):
        # relative to the working directory (the repository root, where
        # 'relev recover' writes), else to the SPEC's folder
        tp = Path(t) if Path(t).is_absolute() or Path(t).exists() else (p.parent / t)
        if not tp.exists():
            raise r.error("optimal_trajectories", f"no file {tp} (export it with 'relev recover' first)")
        traj.append(str(tp.resolve()))
    run = RunOptions(
        r.positive("settle_s", 0.7),
        r.positive("strategy_s", 1.0),
        r.positive("step_s", 2e-5),
        strategies,
        tuple(traj),
    )
    r.finish()

    sample = root.table("sample", optional=True)
    count = sample.integer("count", 0, minimum=1) if sample.has("count") else 0
    seed = sample.integer("seed", 0)
    sample.finish()
    root.finish()

    unbalances = [[tuple(x) for x in disk_sets], [tuple(x) for x in phase_sets]]
    axes = [speeds, masses, *unbalances, forces, durations, stations, directions]
    if count:
        rng = np.random.default_rng(seed)
        combos = []
        for _ in range(count):
            w = float(rng.uniform(min(speeds), max(speeds)))
            m = float(rng.uniform(min(masses), max(masses)))
            rest = [a[int(rng.integers(len(a)))] for a in axes[2:]]
            combos.append((w, m, *rest))
    else:
        # mass outermost: the table reads as one speed sweep per unbalance
        combos = [(w, m, *rest) for m, w, *rest in itertools.product(masses, speeds, *axes[2:])]
    points = tuple(
        SweepPoint(i, w, m, ds, ph, f, dur, st, dirn, start) for i, (w, m, ds, ph, f, dur, st, dirn) in enumerate(combos)
    )
    keys = {pt.key for pt in points}
    if len(keys) != len(points):
        raise ConfigError(p, "grid", "two points of the sweep are identical")
    return SweepSpec(name, description, str(p), points, run, hashlib.sha1(p.read_bytes()).hexdigest()[:16])
