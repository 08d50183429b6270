"""The recovery figure: the OCP's prediction against its replays and the paper's strategies.

Per TDB (columns), four rows: the contact force over the whole comparison,
the contact force and the rotor's offset from the TDB ring (the gap closes at
the clearance) zoomed on the OCP's contact window (where the prediction and
the replay part or agree), and that offset over the whole comparison. The time axis runs until every compared run is
contact-free, or to its end, where the legend says that it is still in rub.
Each run's per-step peak contact force (the one the summary reports) is a
marker: the drawn curves are recorded samples and can miss the top of an
impact.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from relev.model.output import save_figure
from relev.model.simulation.result import SimResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from relev.ocp.recover import Recovery

# run label -> (colour, line style, width, z-order): the replay on top, every trace distinguishable
STYLES = {
    "replay": ("tab:red", "-", 1.4, 5),
    "replay, OCP's rotor": ("tab:orange", "--", 1.1, 4),
    "tdb_together": ("tab:blue", "-", 0.8, 3),
    "tdb_staggered": ("tab:green", "-.", 0.8, 3),
    "tdb_staggered_amb_sync": ("tab:purple", ":", 1.1, 3),
}
MARGIN_S = 0.02
INPUT_WORDS = {"amb": "AMB", "tdb": "TDB", "both": "AMB and TDB"}


def _runs(rec: Recovery) -> list[tuple[str, SimResult]]:
    runs = [(label, r) for label, r in (("replay", rec.replay), ("replay, OCP's rotor", rec.replay_ocp_rotor)) if r]
    return runs + list(rec.strategies.items())


def _label(name: str, run: SimResult, t0: float) -> str:
    end = run.time_to_contact_free(t0)
    if end is None:
        return f"{name} (still in rub at t = {(run.time_s[-1] - t0) * 1e3:.0f} ms)"
    return f"{name} (contact-free after {(end - t0) * 1e3:.1f} ms)"


def _offset_from_ring_mm(run: SimResult, tdb: str) -> np.ndarray:
    """The rotor's radial offset from the TDB ring's centre at the TDB (mm): contact at the clearance."""
    c = run.channels
    dx = c[f"tdb_{tdb}_rotor_x_m"] - c[f"tdb_{tdb}_bearing_x_m"]
    dy = c[f"tdb_{tdb}_rotor_y_m"] - c[f"tdb_{tdb}_bearing_y_m"]
    return np.hypot(dx, dy) * 1e3


def time_span_s(rec: Recovery) -> float:
    """Time after the OCP start that shows every run until it is contact-free (or ends)."""
    t0, span = rec.t0, rec.case.horizon_s
    for _, run in _runs(rec):
        end = run.time_to_contact_free(t0)
        span = max(span, (float(run.time_s[-1]) if end is None else end) - t0 + MARGIN_S)
    return span


def plot_recovery(rec: Recovery, path_stem: str | Path, pdf: bool = False) -> list[Path]:
    """Draw the recovery figure of ``rec`` to ``path_stem``.png (and .pdf)."""
    return save_figure(recovery_figure(rec), path_stem, pdf)


def recovery_figure(rec: Recovery) -> Figure:
    """The recovery figure of ``rec`` (a matplotlib figure, not saved)."""
    import matplotlib.pyplot as plt

    om, sol, case, t0 = rec.setup.model, rec.solution, rec.case, rec.t0
    fig, ax = plt.subplots(4, 2, figsize=(11, 12), sharex="row")
    t_ms = sol.times_s * 1e3
    span_ms = time_span_s(rec) * 1e3
    window_ms = max(case.contact_revolutions, 1) * case.revolution_s * 1e3 * 1.5
    clearance_mm = om.rig.tdb.clearance_m * 1e3
    for j, name in enumerate(om.tdb_names):
        # the gap is the rotor's offset from the ring, which the pistons move
        rel = (om.tdb_rotor[2 * j : 2 * j + 2] - om.tdb_mass[2 * j : 2 * j + 2]) @ sol.x
        r_pred = np.hypot(*rel) * 1e3
        for row, values in ((0, sol.lam_n[j] / 1e3), (1, sol.lam_n[j] / 1e3), (2, r_pred), (3, r_pred)):
            ax[row, j].plot(t_ms, values, "o-", ms=2.5, lw=0.9, color="k", zorder=6, label="OCP prediction")
        for label, run in _runs(rec):
            color, ls, lw, z = STYLES.get(label, ("0.4", "-", 0.8, 2))
            tt = (run.time_s - t0) * 1e3
            force = run.channels[f"tdb_{name}_contact_force_N"] / 1e3
            radius = _offset_from_ring_mm(run, name)
            text = _label(label, run, t0)
            for row, values in ((0, force), (1, force), (2, radius), (3, radius)):
                ax[row, j].plot(tt, values, ls=ls, lw=lw, color=color, zorder=z, label=text)
            peak = run.contact_stats.get(name, {}).get("peak_contact_force_N", 0.0)
            if peak > 0.0:
                k = int(np.argmax(force))
                for row in (0, 1):
                    ax[row, j].plot(tt[k], peak / 1e3, marker="v", color=color, ms=6, ls="none", zorder=7)
        ax[0, j].set_title(f"TDB-{name}: contact force (markers: per-step peaks)", fontsize=9)
        ax[1, j].set_title(f"TDB-{name}: contact force in the OCP's contact window", fontsize=9)
        ax[2, j].set_title(f"TDB-{name}: rotor offset from the ring in the contact window", fontsize=9)
        ax[3, j].set_title(f"TDB-{name}: rotor offset from the ring", fontsize=9)
        for row in (0, 1):
            ax[row, j].set_ylabel("contact force (kN)")
        for row in (2, 3):
            ax[row, j].set_ylabel("rotor offset from the ring (mm)")
            ax[row, j].axhline(clearance_mm, color="k", ls="--", lw=0.6, label="TDB clearance")
        for row, (lo, hi) in ((0, (-2, span_ms)), (1, (-0.2, window_ms)), (2, (-0.2, window_ms)), (3, (-2, span_ms))):
            a = ax[row, j]
            a.axvline(case.horizon_s * 1e3, color="0.5", ls=":", lw=0.8, label="end of the OCP horizon")
            a.set_xlim(lo, hi)
            a.grid(True, alpha=0.3)
            a.set_xlabel("time after the OCP start (ms)")
    handles, labels = ax[3, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=7, frameon=False)
    status = "converged" if sol.success else f"did not converge ({sol.status})"
    title = textwrap.fill(f"{case.name}: {case.description}", 150)
    inputs = INPUT_WORDS.get(case.inputs, case.inputs)
    fig.suptitle(f"{title}\nOptimal recovery with the {inputs} inputs: the OCP {status}", fontsize=9)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig
