"""The recoverability atlas: per strategy, the outcome over speed x unbalance.

Drawn from a stored sweep table alone. Where the table holds several
phase patterns, disk sets or disturbances, one atlas is drawn per
combination (``Atlas.groups``).

Examples
--------
>>> rows = [{"speed_rad_s": 900.0, "mass_kg": 0.02, "strategy": "none", "outcome": "no-rub",
...          "disks": "disk1", "phases_deg": "0/0/0", "disturbance_force_n": 600.0,
...          "disturbance_duration_s": 0.1, "disturbance_station": "disk2", "disturbance_direction_deg": 90.0}]
>>> Atlas(rows).counts()
{'none': {'no-rub': 1}}
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from relev.analysis.coexistence import cell_edges
from relev.analysis.sweep.table import TableError, read_table
from relev.model.output import save_figure

OUTCOMES = ("no-free-orbit", "no-rub", "recovered", "not-recovered", "amb-contact", "n/a", "error")
COLORS = {
    "no-free-orbit": "#bdbdbd",
    "no-rub": "#c6dbef",
    "recovered": "#31a354",
    "not-recovered": "#de2d26",
    "amb-contact": "#6a51a3",
    "n/a": "#ffffff",
    "error": "#000000",
}
GROUP_COLUMNS = (
    "disks",
    "phases_deg",
    "disturbance_force_n",
    "disturbance_duration_s",
    "disturbance_station",
    "disturbance_direction_deg",
)


NUMBER_COLUMNS = ("speed_rad_s", "mass_kg", "disturbance_force_n", "disturbance_duration_s", "disturbance_direction_deg")
COLUMNS = ("speed_rad_s", "mass_kg", "strategy", "outcome", *GROUP_COLUMNS)
"""The columns an atlas is drawn from."""


def load_atlas(path: str | Path) -> Atlas:
    """The atlas of a stored sweep table, refused (:class:`TableError`, naming
    the file, the row and the column) without rows, without the columns
    :data:`COLUMNS`, or with a number column that is not a finite number.

    Returns
    -------
    Atlas
        The table's rows (speeds in rad/s, masses in kg, forces in N, times in s).
    """
    rows = read_table(path, COLUMNS)
    if not rows:
        raise TableError(f"{path}: no rows, nothing to draw")
    for n, r in enumerate(rows, start=1):
        for c in NUMBER_COLUMNS:
            v = r[c]
            if not isinstance(v, float) or not np.isfinite(v):
                raise TableError(f"{path}: row {n}: column {c!r} is {v!r}, not a finite number")
    return Atlas(rows)


class Atlas:
    """The rows of a sweep table (:func:`load_atlas`): speeds in rad/s, masses in kg."""

    def __init__(self, rows: list[dict[str, Any]]) -> None:
        self.rows = rows
        self.strategies = list(dict.fromkeys(r["strategy"] for r in rows))

    def groups(self) -> list[tuple[Any, ...]]:
        return list(dict.fromkeys(tuple(r[c] for c in GROUP_COLUMNS) for r in self.rows))

    def counts(self) -> dict[str, dict[str, int]]:
        """Per strategy, the number of points of each outcome."""
        return {s: dict(Counter(r["outcome"] for r in self.rows if r["strategy"] == s)) for s in self.strategies}

    def recovered_only_by(self) -> dict[str, list[tuple[float, float]]]:
        """(speed, mass) points in rub that exactly one strategy recovered, per strategy."""
        by_point: dict[tuple[float, float, tuple[Any, ...]], dict[str, str]] = {}
        for r in self.rows:
            g = tuple(r[c] for c in GROUP_COLUMNS)
            by_point.setdefault((r["speed_rad_s"], r["mass_kg"], g), {})[r["strategy"]] = r["outcome"]
        out: dict[str, list[tuple[float, float]]] = {s: [] for s in self.strategies}
        for (w, m, _), res in by_point.items():
            ok = [s for s, o in res.items() if o == "recovered"]
            if len(ok) == 1:
                out[ok[0]].append((w, m))
        return out

    def summary(self) -> dict[str, Any]:
        """The row count, the strategies, :meth:`counts`, and per strategy the
        number of rub points only it recovered."""
        return {
            "n_rows": len(self.rows),
            "strategies": self.strategies,
            "outcome_counts": self.counts(),
            "recovered_only_by": {k: len(v) for k, v in self.recovered_only_by().items()},
        }

    def plot(self, path_stem: str | Path, pdf: bool = False, marks: list[tuple[float, float, str]] | None = None) -> list[Path]:
        """One panel per strategy (rows: groups): the outcome over rotor speed
        (rad/s) and unbalance per disk (g); ``marks`` are (speed in rad/s, mass in kg, label).

        Returns
        -------
        list of Path
            ``<path_stem>.png`` (and ``.pdf`` with ``pdf``).
        """
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap

        groups = self.groups()
        ns = len(self.strategies)
        fig, axes = plt.subplots(
            len(groups), ns, figsize=(3.2 * ns + 1.5, 3.2 * len(groups) + 0.8), squeeze=False, sharex=True, sharey=True
        )
        cmap = ListedColormap([COLORS[o] for o in OUTCOMES])
        for gi, g in enumerate(groups):
            rows = [r for r in self.rows if tuple(r[c] for c in GROUP_COLUMNS) == g]
            speeds = np.unique([r["speed_rad_s"] for r in rows])
            masses = np.unique([r["mass_kg"] for r in rows])
            for si, s in enumerate(self.strategies):
                ax = axes[gi, si]
                grid = np.full((len(masses), len(speeds)), np.nan)
                for r in rows:
                    if r["strategy"] == s:
                        i = int(np.searchsorted(masses, r["mass_kg"]))
                        j = int(np.searchsorted(speeds, r["speed_rad_s"]))
                        grid[i, j] = OUTCOMES.index(r["outcome"]) if r["outcome"] in OUTCOMES else OUTCOMES.index("error")
                ax.pcolormesh(
                    cell_edges(speeds),
                    cell_edges(masses * 1e3),
                    grid,
                    cmap=cmap,
                    vmin=-0.5,
                    vmax=len(OUTCOMES) - 0.5,
                    edgecolors="#ffffff",
                    linewidth=0.3,
                )
                for (x, y), label in _grouped(marks or [], speeds, masses).items():
                    ax.plot(x, y * 1e3, "k*", ms=8)
                    ax.annotate(label, (x, y * 1e3), textcoords="offset points", xytext=(3, 3), fontsize=6)
                title = s if len(groups) == 1 else f"{s}\n{g[0]}, {g[1]}, {g[2]:g} N at {g[4]}"
                ax.set_title(title, fontsize=8)
                if gi == len(groups) - 1:
                    ax.set_xlabel("speed (rad/s)")
                if si == 0:
                    ax.set_ylabel("unbalance per disk (g at 35 mm)")
        for o in OUTCOMES:
            axes[0, -1].plot([], [], "s", color=COLORS[o], mec="k", mew=0.3, label=o)
        fig.legend(*axes[0, -1].get_legend_handles_labels(), loc="lower center", ncol=len(OUTCOMES), fontsize=7)
        fig.tight_layout(rect=(0, 0.06, 1, 1))
        return save_figure(fig, path_stem, pdf)


def _grouped(marks: list[tuple[float, float, str]], speeds: np.ndarray, masses: np.ndarray) -> dict[tuple[float, float], str]:
    """Marks inside the grid, one label per point (several names joined)."""
    out: dict[tuple[float, float], list[str]] = {}
    for x, y, label in marks:
        if speeds.min() <= x <= speeds.max() and masses.min() <= y <= masses.max():
            out.setdefault((x, y), []).append(label)
    return {k: ", ".join(v) for k, v in out.items()}
