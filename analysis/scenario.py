"""The paper's scenarios as files (``analysis/scenarios/*.toml``) and their runs.

A scenario file gives the speed profile, the unbalance, disturbances, the
strategies (TDB follow, synchronous AMB compensation) with their times, named
summary windows, and the paper's outcome to compare with. Example::

    [scenario]
    name = "fig5"
    description = "7.5 g per disk, staggered TDB follow"
    duration_s = 2.6
    gravity = true
    paper_outcome = "contact-free"

    [speed]
    constant_rad_s = 1000.0

    [unbalance]
    mass_kg = 7.5e-3
    disks = ["disk1", "disk2", "disk3"]

    [[disturbance]]
    station = "disk2"
    force_n = 600.0
    start_s = 1.2
    duration_s = 0.1

    [[strategy]]
    kind = "tdb_follow"
    tdb = "A"
    start_s = 1.7

Examples
--------
>>> sc = load_scenario("fig5")
>>> sc.name, sc.paper_outcome
('fig5', 'contact-free')
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from relev.analysis.strategies import synchronous_compensation, tdb_follow
from relev.model.config import ConfigError, Table, read_toml
from relev.model.excitation import UnbalanceSpec, read_disturbance, read_unbalance
from relev.model.rig import Rig
from relev.model.rotor import Rotor
from relev.model.simulation.inputs import Disturbance, FollowSchedule, InputSource, SimSetup, SpeedProfile
from relev.model.simulation.result import FINAL_WINDOW
from relev.model.unbalance import Unbalance

SCENARIO_DIR = Path(__file__).parent / "scenarios"
OUTCOMES = ("contact-free", "rub", "bouncing-then-rub")


@dataclass
class SyncSpec:
    disks: tuple[str, ...]
    start_s: float
    stop_s: float
    ramp_s: float


@dataclass
class Scenario:
    """A parsed scenario file (SI units)."""

    name: str
    description: str
    path: str
    duration_s: float
    gravity: bool
    paper_outcome: str
    paper_figure: str
    speed: SpeedProfile
    unbalance_spec: UnbalanceSpec
    disturbances: list[Disturbance]
    follow: list[FollowSchedule]
    synchronous: list[SyncSpec]
    windows: dict[str, tuple[float, float]]
    paper_values: dict[str, float] = field(default_factory=dict)
    notes: str = ""

    def unbalance(self, rig: Rig) -> Unbalance:
        return self.unbalance_spec.unbalance(rig)

    def setup(self, rotor: Rotor, rig: Rig, extra_inputs: list[InputSource] | None = None) -> SimSetup:
        """The simulation set-up, with the synchronous compensation computed
        from the linear model at the scenario speed."""
        ub = self.unbalance(rig)
        inputs: list[InputSource] = list(extra_inputs or [])
        for sc in self.synchronous:
            w = float(self.speed.speed(np.array([sc.start_s]))[0])
            inputs.append(synchronous_compensation(rotor, rig, ub.subset(sc.disks), w, sc.start_s, sc.stop_s, ramp_s=sc.ramp_s))
        return SimSetup(
            duration_s=self.duration_s,
            speed=self.speed,
            unbalance=ub,
            gravity=self.gravity,
            disturbances=list(self.disturbances),
            follow=list(self.follow),
            inputs=inputs,
        )

    def strategy_events(self) -> list[tuple[float, str]]:
        ev = [(f.start_s, f"TDB-{f.tdb} follow") for f in self.follow]
        for s in self.synchronous:
            ev += [(s.start_s, "sync AMB on"), (s.stop_s, "sync AMB off")]
        ev += [(d.start_s, "disturbance") for d in self.disturbances]
        return sorted(ev)


def scenario_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    return SCENARIO_DIR / f"{name_or_path}.toml"


def load_scenario(name_or_path: str | Path, rig: Rig | None = None) -> Scenario:
    """Read and check a scenario file (a name looks in ``analysis/scenarios``).

    With ``rig``, station, disk and TDB names are checked against it.
    """
    p = scenario_path(name_or_path)
    root = Table(read_toml(p), p)
    s = root.table("scenario")
    name = s.string("name")
    description = s.string("description", "")
    duration = s.positive("duration_s")
    gravity = s.boolean("gravity", True)
    outcome = s.string("paper_outcome", choices=OUTCOMES)
    figure = s.string("paper_figure", "")
    notes = s.string("notes", "")
    s.finish()

    sp = root.table("speed")
    if sp.has("constant_rad_s"):
        speed = SpeedProfile.constant(sp.positive("constant_rad_s"))
    else:
        times = sp.numbers("times_s")
        speeds = sp.numbers("speeds_rad_s", length=len(times))
        if len(times) < 1 or any(b <= a for a, b in itertools.pairwise(times)):
            raise sp.error("times_s", "must be a strictly increasing list")
        if any(w < 0 for w in speeds):
            raise sp.error("speeds_rad_s", "speeds must not be negative")
        speed = SpeedProfile(tuple(times), tuple(speeds))
    sp.finish()

    unbalance = read_unbalance(root.table("unbalance"))
    dists = []
    for d in root.tables("disturbance", optional=True):
        dists.append(read_disturbance(d))
        # a disturbance after the end would never act: the file means another run
        if dists[-1].start_s >= duration:
            raise d.error("start_s", f"must be before the end of the run (scenario.duration_s = {duration:g} s)")

    follow, sync = [], []
    for st in root.tables("strategy", optional=True):
        kind = st.string("kind", choices=("tdb_follow", "amb_synchronous"))
        start = st.nonnegative("start_s")
        if start >= duration:
            raise st.error("start_s", f"must be before the end of the run (scenario.duration_s = {duration:g} s)")
        if kind == "tdb_follow":
            stop = st.positive("stop_s", float("inf"))
            if stop <= start:
                raise st.error("stop_s", f"must be after start_s ({start:g} s)")
            follow.append(tdb_follow(st.string("tdb"), start, stop, st.positive("gain", 1.0)))
        else:
            stop = st.positive("stop_s")
            if stop <= start:
                raise st.error("stop_s", f"must be after start_s ({start:g} s)")
            sync.append(SyncSpec(tuple(st.strings("disks")), start, stop, st.nonnegative("ramp_s", 0.0)))
        st.finish()

    windows = {}
    wt = root.table("windows", optional=True)
    for k in list(wt.data):
        a, b = wt.numbers(k, length=2)
        if b <= a:
            raise wt.error(k, "a window is [start_s, end_s] with end after start")
        # a window summarises the run: one outside it would summarise nothing
        if a < 0.0 or b > duration * (1 + 1e-12):
            raise wt.error(k, f"[{a:g}, {b:g}] s lies outside the run [0, {duration:g}] s (scenario.duration_s)")
        windows[k] = (a, b)
    wt.finish()

    pv = root.table("paper", optional=True)
    paper_values = {k: pv.number(k) for k in list(pv.data)}
    pv.finish()
    root.finish()

    sc = Scenario(
        name,
        description,
        str(p),
        duration,
        gravity,
        outcome,
        figure,
        speed,
        unbalance,
        dists,
        follow,
        sync,
        windows,
        paper_values,
        notes,
    )
    if rig is not None:
        check_against_rig(sc, rig, p)
    return sc


def check_against_rig(sc: Scenario, rig: Rig, path: Path | str) -> None:
    disks = {d.name for d in rig.disks}
    stations = set(rig.station_positions())
    tdbs = {t.name for t in rig.tdb.stations}
    sc.unbalance_spec.check(rig, path)
    for i, d in enumerate(sc.disturbances):
        if d.station not in stations:
            raise ConfigError(path, f"disturbance[{i}].station", f"no station {d.station!r} (has {sorted(stations)})")
    for i, f in enumerate(sc.follow):
        if f.tdb not in tdbs:
            raise ConfigError(path, f"strategy[{i}].tdb", f"no TDB {f.tdb!r} (has {sorted(tdbs)})")
    for s in sc.synchronous:
        for d in s.disks:
            if d not in disks:
                raise ConfigError(path, "strategy.disks", f"no disk {d!r} on rig {rig.name!r}")


FULL_RUB_FRACTION = 0.9
RUB_WINDOW_S = 0.1


def rub_windows(channels: dict[str, Any], tdb: str, window_s: float = RUB_WINDOW_S) -> list[tuple[float, float]]:
    """Windows of ``window_s`` in which a TDB is in contact more than 90 % of the time (full rub)."""
    import numpy as np

    t = channels["time_s"]
    lam = channels[f"tdb_{tdb}_contact_force_N"]
    out = []
    if len(t) < 2:
        return out
    edges = np.arange(t[0], t[-1] + 1e-12, window_s)
    for a, b in itertools.pairwise(edges):
        m = (t >= a) & (t < b)
        if m.any() and np.mean(lam[m] > 0) > FULL_RUB_FRACTION:
            out.append((float(a), float(b)))
    return out


def classify(summary: dict[str, Any], channels: dict[str, Any], run_up: bool) -> str:
    """What the run shows, in the paper's vocabulary.

    Constant speed: ``contact-free`` (no contact in the final
    :data:`~relev.model.simulation.result.RECOVERED_WINDOW_S`), ``full rub``
    (a TDB in contact > 90 % of the final window) or ``intermittent rub``. A
    run-up: ``bouncing-then-rub`` if contact starts and later turns into full
    rub, ``bouncing`` if it never does, ``contact-free`` without contact.
    """
    if summary["status"] != "complete":
        return "partial run"
    tdbs = summary["tdb"]
    if run_up:
        first = [v["first_contact_s"] for v in tdbs.values() if v["first_contact_s"] is not None]
        if not first:
            return "contact-free"
        full = [w for name in tdbs for w in rub_windows(channels, name) if w[0] >= min(first) + RUB_WINDOW_S]
        return "bouncing-then-rub" if full else "bouncing"
    if summary["contact_free_at_end"]:
        return "contact-free"
    fr = max(v["windows"][FINAL_WINDOW]["contact_fraction"] for v in tdbs.values())
    return "full rub" if fr > FULL_RUB_FRACTION else "intermittent rub"


def outcome_label(summary: dict[str, Any], channels: dict[str, Any], run_up: bool) -> str:
    """:func:`classify` with where it happens: ``full rub at TDB-A``,
    ``contact-free``, ``stopped: <reason>``; the label ensemble members are
    compared by."""
    if summary["status"] != "complete":
        return "stopped: " + str(summary.get("message", "")).split(" at t =")[0]
    kind = classify(summary, channels, run_up)
    if kind in ("contact-free", "bouncing"):
        return kind
    if run_up:
        # where the full rub of the run-up was, whether or not it outlasts the run
        where = [f"TDB-{name}" for name in summary["tdb"] if rub_windows(channels, name)]
    else:
        final = {name: v["windows"][FINAL_WINDOW]["contact_fraction"] for name, v in summary["tdb"].items()}
        where = [f"TDB-{name}" for name, frac in final.items() if frac > 0.0]
    return f"{kind} at {' and '.join(where)}" if where else kind


def agrees(paper: str, observed: str) -> bool:
    if paper == "rub":
        return observed in ("full rub", "intermittent rub")
    return paper == observed
