"""Result of a high-fidelity run: channels with units, contact summary, export.

Examples
--------
>>> import numpy as np
>>> t = np.linspace(0, 1, 11)
>>> r = SimResult({"time_s": t, "tdb_A_contact_force_N": 0 * t}, {"time_s": "s"},
...               "complete", "", 0.1, 1.0, 100, 2.0, 3, {}, {}, None, {}, None)
>>> r.contact_free_between(0.8, 1.0)
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from relev.model.timeseries import TimeSeries

RECOVERED_WINDOW_S = 0.5
"""A run is contact-free at its end (has *recovered*) when no TDB is in
contact over its last ``RECOVERED_WINDOW_S``; a disturbed rotor is in
persistent rub when it is not. Every study uses this one window."""
FINAL_WINDOW = f"final_{RECOVERED_WINDOW_S:g}s"
"""The name of that window in a run's summary (:meth:`SimResult.tdb_summary`)."""


def build_channels(sm: Any, rec: np.ndarray, setup: Any, opt: Any) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Name the kernel's record columns and add derived channels."""
    ch: dict[str, np.ndarray] = {}
    un: dict[str, str] = {}

    def put(name: str, data: np.ndarray, unit: str) -> None:
        ch[name] = np.asarray(data, dtype=float)
        un[name] = unit

    col = 0
    t = rec[:, col]
    col += 1
    put("time_s", t, "s")
    put("speed_rad_s", setup.speed.speed(t), "rad/s")
    na, nt = sm.n_axes, sm.n_tdb
    ax = sm.axis_names
    tdb = sm.tdb_names
    y = rec[:, col : col + sm.ymat.shape[0]]
    col += sm.ymat.shape[0]
    lam = rec[:, col : col + nt]
    col += nt
    fnl = rec[:, col : col + na + 2 * nt]
    col += na + 2 * nt
    for k, name in enumerate(ax):
        put(f"amb_{name}_displacement_m", y[:, k], "m")
    for k, name in enumerate(ax):
        put(f"amb_{name}_force_N", fnl[:, k], "N")
    for k, name in enumerate(ax):
        put(f"amb_{name}_current_A", rec[:, col + 3 * k], "A")
        put(f"amb_{name}_command_A", rec[:, col + 3 * k + 1], "A")
        put(f"amb_{name}_input_A", rec[:, col + 3 * k + 2], "A")
    col += 3 * na
    piston = rec[:, col : col + 6 * nt]
    col += 6 * nt
    for j, name in enumerate(tdb):
        rx, ry = y[:, na + 2 * j], y[:, na + 2 * j + 1]
        bx, by = y[:, na + 2 * nt + 2 * j], y[:, na + 2 * nt + 2 * j + 1]
        put(f"tdb_{name}_rotor_x_m", rx, "m")
        put(f"tdb_{name}_rotor_y_m", ry, "m")
        put(f"tdb_{name}_rotor_radius_m", np.hypot(rx, ry), "m")
        put(f"tdb_{name}_bearing_x_m", bx, "m")
        put(f"tdb_{name}_bearing_y_m", by, "m")
        put(f"tdb_{name}_bearing_radius_m", np.hypot(bx, by), "m")
        put(f"tdb_{name}_relative_radius_m", np.hypot(rx - bx, ry - by), "m")
        put(f"tdb_{name}_contact_force_N", lam[:, j], "N")
        fx, fy = fnl[:, na + 2 * j], fnl[:, na + 2 * j + 1]
        put(f"tdb_{name}_contact_fx_N", fx, "N")
        put(f"tdb_{name}_contact_fy_N", fy, "N")
        for d, c in enumerate("xy"):
            base = 3 * (2 * j + d)
            put(f"tdb_{name}_piston_{c}_m", piston[:, base], "m")
            put(f"tdb_{name}_piston_demand_{c}_m", piston[:, base + 1], "m")
            put(f"tdb_{name}_actuator_force_{c}_N", piston[:, base + 2], "N")
        put(f"tdb_{name}_piston_radius_m", np.hypot(piston[:, 6 * j], piston[:, 6 * j + 3]), "m")
    for r, name in enumerate(sm.out_names):
        put(f"{name}_m", rec[:, col + r], "m")
    col += len(sm.out_names)
    theta = setup.speed.angle(t)
    fx = np.zeros_like(t)
    fy = np.zeros_like(t)
    for d in setup.disturbances:
        dx, dy = d.force_xy(t, theta)
        fx += dx
        fy += dy
    put("disturbance_fx_N", fx, "N")
    put("disturbance_fy_N", fy, "N")
    put("disturbance_N", np.hypot(fx, fy), "N")
    put("newton_iterations", rec[:, col], "-")
    return ch, un


@dataclass
class SimResult:
    """A simulated run: sampled channels, run statistics and the final state.

    Attributes
    ----------
    channels, units : dict
        Sampled series by name, SI units in the names and in ``units``
        (``time_s``, ``tdb_B_contact_force_N``, ``amb_A_p45_current_A``, ...).
    status, message : str
        ``"complete"`` or ``"partial"`` (the run stopped early; ``message`` says why).
    wall_time_s, simulated_time_s : float
        Wall time of the stepping loop and simulated time (s).
    steps : int
        Newmark steps taken.
    contact_stats : dict
        Per TDB, resolved at every step: contact time (s) and fraction, first
        and last contact (s), peak force and first-contact peak force (N).
    energy : dict
        The energy balance (J) and its relative residual.
    final_state
        The :class:`relev.model.simulation.runner.SimState` at the end, to continue from.
    """

    channels: dict[str, np.ndarray]
    units: dict[str, str]
    status: str
    message: str
    wall_time_s: float
    simulated_time_s: float
    steps: int
    newton_iterations_mean: float
    newton_iterations_max: int
    contact_stats: dict[str, dict[str, Any]]
    energy: dict[str, float]
    final_state: Any
    metadata: dict[str, Any] = field(default_factory=dict)
    options: Any = None
    snapshots: list[Any] = field(default_factory=list)

    @property
    def partial(self) -> bool:
        return self.status != "complete"

    @property
    def time_s(self) -> np.ndarray:
        return self.channels["time_s"]

    @property
    def tdb_names(self) -> list[str]:
        return sorted({k.split("_")[1] for k in self.channels if k.startswith("tdb_") and k.endswith("_contact_force_N")})

    def window(self, t0: float, t1: float) -> np.ndarray:
        t = self.time_s
        return (t >= t0) & (t <= t1)

    @property
    def peak_contact_force_N(self) -> float:
        """The largest contact force of the run at any TDB, from the per-step
        record (the recorded channels may skip the peak of a short impact)."""
        return max((float(v["peak_contact_force_N"]) for v in self.contact_stats.values()), default=0.0)

    def most_loaded_tdb(self, t0: float, t1: float) -> str:
        """The TDB with the largest mean contact force over ``[t0, t1]``."""
        w = self.window(t0, t1)
        return max(self.tdb_names, key=lambda n: float(np.mean(self.channels[f"tdb_{n}_contact_force_N"][w])))

    def contact_free_between(self, t0: float, t1: float) -> bool:
        """No contact at any TDB in ``[t0, t1]``.

        Uses the per-step contact record (last contact time) when available,
        and the recorded samples otherwise.
        """
        for name in self.tdb_names:
            stats = self.contact_stats.get(name)
            if stats is not None:
                last = stats.get("last_contact_s")
                if last is not None and last >= t0:
                    return False
                continue
            if np.any(self.channels[f"tdb_{name}_contact_force_N"][self.window(t0, t1)] > 0):
                return False
        return True

    @property
    def contact_free_at_end(self) -> bool:
        t1 = float(self.time_s[-1]) if len(self.time_s) else 0.0
        return (not self.partial) and self.contact_free_between(t1 - RECOVERED_WINDOW_S, t1)

    def time_to_contact_free(self, after_s: float) -> float | None:
        """Last contact time (at any TDB) after ``after_s``, if contact has ended."""
        if not self.contact_free_at_end:
            return None
        last = [s.get("last_contact_s") for s in self.contact_stats.values()]
        last = [x for x in last if x is not None]
        return max(last) if last else after_s

    def tdb_summary(self, windows: dict[str, tuple[float, float]] | None = None) -> dict[str, Any]:
        """Per TDB: the whole-run peak from the per-step record, and per window
        the statistics of the recorded samples. A window's peak is taken every
        ``record_every`` steps and can miss the top of a short impact."""
        out = {}
        t = self.time_s
        windows = dict(windows or {})
        if len(t):
            windows.setdefault("whole_run", (float(t[0]), float(t[-1])))
            windows.setdefault(FINAL_WINDOW, (float(t[-1]) - RECOVERED_WINDOW_S, float(t[-1])))
        for name in self.tdb_names:
            lam = self.channels[f"tdb_{name}_contact_force_N"]
            rr = self.channels[f"tdb_{name}_rotor_radius_m"]
            stats = self.contact_stats.get(name, {})
            win = {}
            for wname, (a, b) in windows.items():
                m = self.window(a, b)
                win[wname] = {
                    "t0_s": a,
                    "t1_s": b,
                    "peak_contact_force_N": float(lam[m].max()) if m.any() else 0.0,
                    "mean_contact_force_N": float(lam[m].mean()) if m.any() else 0.0,
                    "contact_fraction": float(np.mean(lam[m] > 0)) if m.any() else 0.0,
                    "max_rotor_radius_m": float(rr[m].max()) if m.any() else 0.0,
                    "mean_rotor_radius_m": float(rr[m].mean()) if m.any() else 0.0,
                }
            out[name] = {
                "peak_contact_force_N": float(stats.get("peak_contact_force_N", lam.max() if len(lam) else 0.0)),
                "mean_contact_force_N": float(lam.mean()) if len(lam) else 0.0,
                "contact_fraction": float(stats.get("contact_fraction", np.mean(lam > 0) if len(lam) else 0.0)),
                "max_rotor_radius_m": float(rr.max()) if len(rr) else 0.0,
                "first_contact_s": stats.get("first_contact_s"),
                "last_contact_s": stats.get("last_contact_s"),
                "windows": win,
            }
        return out

    def summary(self, windows: dict[str, tuple[float, float]] | None = None) -> dict[str, Any]:
        return {
            "status": self.status,
            "message": self.message,
            "contact_free_at_end": self.contact_free_at_end,
            "tdb": self.tdb_summary(windows),
            "wall_time_s": self.wall_time_s,
            "simulated_time_s": self.simulated_time_s,
            "wall_per_simulated_s": self.wall_time_s / max(self.simulated_time_s, 1e-300),
            "steps": self.steps,
            "step_s": getattr(self.options, "step_s", None),
            "newton_iterations_mean": self.newton_iterations_mean,
            "newton_iterations_max": self.newton_iterations_max,
            "energy_audit": self.energy,
            "metadata": self.metadata,
        }

    def timeseries(self) -> TimeSeries:
        meta = dict(self.metadata)
        meta.update({"status": self.status, "partial": self.partial, "message": self.message})
        return TimeSeries(self.channels, self.units, meta)

    def export(self, path_stem: str | Path, formats: tuple[str, ...] = ("csv", "mat", "npz")) -> list[Path]:
        """Write the channels with their units and metadata as ``<path_stem>.<format>``.

        Returns
        -------
        list of Path
            The files written (each atomically), one per format.
        """
        return self.timeseries().write(path_stem, formats)
