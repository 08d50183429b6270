"""Where does a disturbance leave the rotor in persistent rub? A speed x unbalance map.

For each (speed, unbalance mass per disk, at the phases ``MAP_PHASES_DEG``:
Disks 1 and 3 turned by +10 / -10 deg, as in the scenario and case files, so
that the rotor's end-to-end symmetry does not leave the rub side to
rounding) the rotor starts on its steady
contact-free orbit (linear closed loop, then the nonlinear simulation), takes
the disturbance, and is watched for ``observe_s`` after it. Outcomes:

``no-free-orbit``
    the linear orbit at a TDB already exceeds the clearance: there is no
    contact-free orbit to start from;
``free``
    contact (if any) has ended by the last
    :data:`~relev.model.simulation.result.RECOVERED_WINDOW_S` of the run;
``rub``
    contact continues to the end: co-existing contact-free and rub orbits.
    A rub is called *full* when one TDB is in contact during more than
    ``FULL_RUB_FRACTION`` of the final window (a steady rub), else
    *intermittent* (bouncing);
``amb-contact``
    the rotor reached the AMB pole faces (the run stops there);
``failed``
    any other solver stop.

Examples
--------
>>> OUTCOME_CODES["rub"]
'R'
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from relev.model.linear_system import orbit_semi_major, synchronous_response
from relev.model.output import save_figure
from relev.model.progress import Progress
from relev.model.rig import Rig, load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.assembly import build_sim_model
from relev.model.simulation.inputs import Disturbance, SpeedProfile
from relev.model.simulation.result import FINAL_WINDOW
from relev.model.simulation.rub import bring_into_rub
from relev.model.simulation.runner import SimOptions
from relev.model.unbalance import Unbalance

OUTCOME_CODES = {"no-free-orbit": "C", "free": ".", "rub": "R", "amb-contact": "A", "failed": "X"}
NO_FREE_ORBIT_FRACTION = 0.97
FULL_RUB_FRACTION = 0.9


@dataclass(frozen=True)
class MapPoint:
    speed_rad_s: float
    mass_kg: float
    outcome: str
    mean_contact_force_N: float
    max_rotor_radius_m: float
    linear_orbit_m: float
    message: str = ""
    contact_fraction: float = float("nan")

    @property
    def full_rub(self) -> bool:
        return self.outcome == "rub" and self.contact_fraction > FULL_RUB_FRACTION


def linear_tdb_orbit(rig: Rig, rotor: Any, ub: Unbalance, speed: float) -> float:
    q = synchronous_response(rotor, rig, speed, ub.phasor(rotor, speed), "controller")
    return max(float(orbit_semi_major(*(rotor.translation_map(f"tdb_{t.name}") @ q))) for t in rig.tdb.stations)


MAP_PHASES_DEG = (10.0, 0.0, -10.0)


def run_point(
    rig_path: str | None,
    speed: float,
    mass_kg: float,
    disturbance: Disturbance,
    observe_s: float,
    options: SimOptions,
    disks: tuple[str, ...] | None = None,
    phases_deg: tuple[float, ...] = MAP_PHASES_DEG,
) -> MapPoint:
    """One map point (a top-level function so that worker processes can run it).

    ``phases_deg`` gives one phase per disk of ``disks`` (default: every disk
    of the rig, in order)."""
    rig = load_rig(rig_path)
    rotor = build_rotor(rig)
    names = disks or tuple(d.name for d in rig.disks)
    if len(phases_deg) != len(names):
        raise ValueError(f"{len(phases_deg)} phases for {len(names)} disks {names}")
    ub = Unbalance.on_disks(rig, {d: mass_kg for d in names}, dict(zip(names, phases_deg)))
    lin = linear_tdb_orbit(rig, rotor, ub, speed)
    if lin > NO_FREE_ORBIT_FRACTION * rig.tdb.clearance_m:
        return MapPoint(speed, mass_kg, "no-free-orbit", float("nan"), float("nan"), lin)
    sm = build_sim_model(rig, rotor)
    rub = bring_into_rub(sm, ub, SpeedProfile.constant(speed), disturbance, observe_s, options)
    res = rub.run
    if rub.stopped:
        kind = "amb-contact" if rub.stopped == "amb-contact" else "failed"
        return MapPoint(speed, mass_kg, kind, float("nan"), float("nan"), lin, res.message)
    s = res.summary()
    final = [v["windows"][FINAL_WINDOW] for v in s["tdb"].values()]
    outcome = "rub" if rub.in_rub else "free"
    return MapPoint(
        speed,
        mass_kg,
        outcome,
        max(f["mean_contact_force_N"] for f in final),
        max(f["max_rotor_radius_m"] for f in final),
        lin,
        contact_fraction=max(f["contact_fraction"] for f in final),
    )


@dataclass
class CoexistenceMap:
    speeds_rad_s: np.ndarray
    masses_kg: np.ndarray
    points: list[MapPoint]
    disturbance: Disturbance
    observe_s: float
    phases_deg: tuple[float, ...] = MAP_PHASES_DEG

    def grid(self, field: str = "outcome") -> np.ndarray:
        g = np.empty((len(self.masses_kg), len(self.speeds_rad_s)), dtype=object)
        for p in self.points:
            i = int(np.argmin(np.abs(self.masses_kg - p.mass_kg)))
            j = int(np.argmin(np.abs(self.speeds_rad_s - p.speed_rad_s)))
            g[i, j] = getattr(p, field)
        return g

    def text(self) -> str:
        g = self.grid()
        lines = ["mass_g \\ speed " + " ".join(f"{w:5.0f}" for w in self.speeds_rad_s)]
        full = self.grid("full_rub")
        for i, m in enumerate(self.masses_kg):
            codes = [OUTCOME_CODES[o] + ("*" if f else "") for o, f in zip(g[i], full[i])]
            lines.append(f"{m * 1e3:6.1f}         " + " ".join(f"{c:>5}" for c in codes))
        lines.append("C no free orbit, . contact-free after, R rub (R* full rub), A AMB contact, X failed")
        return "\n".join(lines)

    def rub_region(self) -> list[dict[str, float]]:
        return [
            {
                "speed_rad_s": p.speed_rad_s,
                "mass_kg": p.mass_kg,
                "mean_contact_force_N": p.mean_contact_force_N,
                "contact_fraction": p.contact_fraction,
                "full_rub": p.full_rub,
            }
            for p in self.points
            if p.outcome == "rub"
        ]

    def to_dict(self) -> dict[str, Any]:
        return {
            "speeds_rad_s": self.speeds_rad_s,
            "masses_kg": self.masses_kg,
            "disturbance": self.disturbance.__dict__,
            "observe_s": self.observe_s,
            "unbalance_phases_deg": self.phases_deg,
            "legend": OUTCOME_CODES,
            "map": self.text().splitlines(),
            "points": [{**p.__dict__, "full_rub": p.full_rub} for p in self.points],
            "rub_region": self.rub_region(),
        }

    def plot(self, path_stem: str | Path, pdf: bool = False, marks: list[tuple[float, float, str]] | None = None) -> list[Path]:
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap

        order = ["no-free-orbit", "free", "rub", "amb-contact", "failed"]
        colors = ["#bbbbbb", "#9ecae1", "#de2d26", "#6a51a3", "#000000"]
        g = self.grid()
        idx = np.vectorize(lambda o: order.index(o))(g).astype(float)
        fig, ax = plt.subplots(figsize=(8, 4.5))
        w, m = self.speeds_rad_s, self.masses_kg * 1e3
        cmap = ListedColormap(colors)
        ax.pcolormesh(cell_edges(w), cell_edges(m), idx, cmap=cmap, vmin=-0.5, vmax=len(order) - 0.5, shading="flat")
        for k, name in enumerate(order):
            ax.plot([], [], "s", color=colors[k], label=name)
        for p in self.points:
            if p.outcome == "rub":
                label = f"{p.mean_contact_force_N:.0f}" + ("*" if p.full_rub else "")
                ax.text(p.speed_rad_s, p.mass_kg * 1e3, label, ha="center", va="center", fontsize=6, color="w")
        for x, y, label in marks or []:
            ax.plot(x, y * 1e3, "k*", ms=9)
            ax.annotate(label, (x, y * 1e3), textcoords="offset points", xytext=(4, 4), fontsize=7)
        ax.set_xlabel("rotor speed (rad/s)")
        ax.set_ylabel("unbalance per disk (g at 35 mm)")
        d = self.disturbance
        ax.set_title(
            f"After {d.force_n:.0f} N for {d.duration_s:g} s at {d.station}: outcome (numbers: mean rub force in N, * full rub)",
            fontsize=9,
        )
        ax.legend(fontsize=7, loc="upper right")
        return save_figure(fig, path_stem, pdf)


def cell_edges(x: np.ndarray) -> np.ndarray:
    """Cell boundaries around grid values, for ``pcolormesh``."""
    x = np.asarray(x, dtype=float)
    if len(x) == 1:
        return np.array([x[0] - 0.5, x[0] + 0.5])
    mid = 0.5 * (x[1:] + x[:-1])
    return np.concatenate([[2 * x[0] - mid[0]], mid, [2 * x[-1] - mid[-1]]])


def coexistence_map(
    speeds_rad_s: np.ndarray | list[float],
    masses_kg: np.ndarray | list[float],
    disturbance: Disturbance,
    observe_s: float = 1.0,
    options: SimOptions | None = None,
    rig_path: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    phases_deg: tuple[float, ...] = MAP_PHASES_DEG,
) -> CoexistenceMap:
    """Run the grid on ``workers`` processes (default: one per core), each disk
    at its phase of ``phases_deg``."""
    opt = options or SimOptions(step_s=2e-5, energy_audit="off", progress=False)
    speeds = np.asarray(speeds_rad_s, dtype=float)
    masses = np.asarray(masses_kg, dtype=float)
    jobs = [(float(w), float(m)) for m in masses for w in speeds]
    prog = Progress("coexistence map", len(jobs), "points", progress)
    points = []
    n_workers = (os.cpu_count() or 1) if workers is None else workers
    if n_workers <= 1:
        for k, (w, m) in enumerate(jobs):
            points.append(run_point(rig_path, w, m, disturbance, observe_s, opt, phases_deg=phases_deg))
            prog.update(k + 1)
    else:
        with ProcessPoolExecutor(n_workers) as ex:
            futs = [ex.submit(run_point, rig_path, w, m, disturbance, observe_s, opt, None, phases_deg) for w, m in jobs]
            try:
                for k, f in enumerate(futs):
                    # a worker's exception (a ConfigError among them) is raised here as it was
                    points.append(f.result())
                    prog.update(k + 1)
            except BaseException:
                # the points not yet started are dropped, not run before the error surfaces
                ex.shutdown(wait=False, cancel_futures=True)
                raise
    prog.close()
    return CoexistenceMap(speeds, masses, points, disturbance, observe_s, tuple(phases_deg))
