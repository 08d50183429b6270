"""Campbell diagram and critical speeds.

Modes are the poles, over a speed grid, of the ``control`` system of a
:class:`relev.analysis.closed_loop.ClosedLoop` (or the eigenvalues of a
:class:`relev.model.linear_system.LinearSystem`, by ``numpy``), tracked from
speed to speed by the modal assurance criterion of their rotor displacement
shapes (eigenvectors of the system's state matrix). The tracking runs on the
system truncated to its rotor modes below ``TRACKING_CUTOFF_RAD_S`` (for the
designed loop a dense eigen-solve of 88 states instead of 368 per speed); each critical speed it
finds is refined on the whole system. Each tracked mode gets a whirl
direction (from the sense of rotation of its node orbits) and a kind:
``rigid`` when a straight line explains its translational shape (residual
below 20 %), else ``flexural``. Critical speeds are the crossings of forward
modes with the 1x line, refined by fixed-point iteration on
``Im(lambda)(Omega) = Omega``.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> from relev.analysis.closed_loop import closed_loop_over_speed
>>> rig = load_rig()
>>> rotor = build_rotor(rig)
>>> loop = closed_loop_over_speed(rotor, rig, bearing="equivalent")
>>> res = campbell(loop, rotor.nodes_m, speeds_rad_s=[0.0, 500.0, 1000.0], w_max_rad_s=1000.0)
>>> res.frequencies_rad_s.shape
(3, 6)
>>> [c.kind for c in res.critical_speeds], round(res.critical_speeds[-1].speed_rad_s)
(['rigid', 'rigid', 'flexural'], 842)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from relev.analysis.closed_loop import ClosedLoop
from relev.model.linear_system import LinearSystem
from relev.model.output import save_figure
from relev.model.rotor import DOF_PER_NODE, U, V

RIGID_RESIDUAL = 0.2
# rotor modes to 50,000 rad/s (32 of 172 for the Bath rig) track the modes
# below 4,000 rad/s within 2e-5 in frequency and 5e-4 in log decrement
# (benchmarks/campbell.py)
TRACKING_CUTOFF_RAD_S = 5.0e4


def _eigenpairs(sys: LinearSystem | ClosedLoop, speed: float, w_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues with imaginary part in ``(0, w_max)`` and their right eigenvectors.

    For a :class:`ClosedLoop` these are the poles of its ``control`` system
    at the speed, taken with the eigenvectors the tracking needs from the
    system's state matrix (``StateSpace.poles()`` gives the same eigenvalues
    without them, at the same cost).
    """
    a = sys.at(speed).A if isinstance(sys, ClosedLoop) else sys.A(speed)
    lam, vec = np.linalg.eig(a)
    keep = (lam.imag > 1e-3) & (lam.imag < w_max)
    return lam[keep], vec[:, keep]


def _modes(sys: LinearSystem | ClosedLoop, speed: float, w_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Oscillatory modes below ``w_max``: eigenvalues and (2*nodes) translations."""
    lam, vec = _eigenpairs(sys, speed, w_max)
    q = sys.expansion @ vec[: sys.n_dof]
    u = q[U::DOF_PER_NODE]
    v = q[V::DOF_PER_NODE]
    shapes = np.vstack([u, v])
    norm = np.linalg.norm(shapes, axis=0)
    # modes of controller states alone carry no rotor motion
    real_mode = norm > 1e-8 * np.linalg.norm(vec, axis=0)
    shapes = shapes[:, real_mode] / norm[real_mode]
    lam = lam[real_mode]
    order = np.argsort(lam.imag)
    return lam[order], shapes[:, order]


def whirl_of(shape: np.ndarray) -> str:
    """Forward if the node orbits turn with the spin (x towards y)."""
    n = shape.shape[0] // 2
    u, v = shape[:n], shape[n:]
    # orbit sense of u = Re(U e^{jwt}), v = Re(V e^{jwt}): Im(conj(U) V) < 0 is x->y
    s = float(np.sum(np.imag(np.conj(u) * v)))
    return "forward" if s < 0 else "backward"


def rigid_residual(shape: np.ndarray, nodes_m: np.ndarray) -> float:
    """Relative residual of the best straight-line fit of the translations."""
    n = shape.shape[0] // 2
    basis = np.column_stack([np.ones_like(nodes_m), nodes_m])
    res = 0.0
    for part in (shape[:n], shape[n:]):
        coef, *_ = np.linalg.lstsq(basis, part, rcond=None)
        res += float(np.linalg.norm(part - basis @ coef) ** 2)
    return float(np.sqrt(res) / np.linalg.norm(shape))


def _mac(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    num = np.abs(a.conj().T @ b) ** 2
    return num / np.outer(np.sum(np.abs(a) ** 2, axis=0), np.sum(np.abs(b) ** 2, axis=0))


@dataclass
class CriticalSpeed:
    """A crossing of a forward mode with the 1x line.

    Attributes
    ----------
    kind : str
        ``"rigid"`` or ``"flexural"``.
    index : int
        Its rank among the critical speeds of its kind (1, 2, ...).
    whirl : str
        ``"forward"``.
    speed_rad_s : float
        The speed (rad/s) where the mode's damped frequency equals it.
    log_dec : float
        The mode's logarithmic decrement there.
    mode : int
        Its column in :attr:`CampbellResult.frequencies_rad_s`.
    """

    kind: str
    index: int
    whirl: str
    speed_rad_s: float
    log_dec: float
    mode: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "index": self.index,
            "whirl": self.whirl,
            "speed_rad_s": self.speed_rad_s,
            "log_dec": self.log_dec,
        }


@dataclass
class CampbellResult:
    """Tracked modes over speed.

    Attributes
    ----------
    speeds_rad_s : ndarray, (n_speeds,)
    frequencies_rad_s, log_dec : ndarray, (n_speeds, n_modes)
        Damped natural frequency and logarithmic decrement of each tracked mode.
    whirl, kind : list of str, per mode (at the middle of the speed range)
    critical_speeds : list of CriticalSpeed
    """

    label: str
    speeds_rad_s: np.ndarray
    frequencies_rad_s: np.ndarray
    log_dec: np.ndarray
    whirl: list[str]
    kind: list[str]
    critical_speeds: list[CriticalSpeed]

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.label,
            "speeds_rad_s": self.speeds_rad_s,
            "modes": [
                {
                    "whirl": self.whirl[m],
                    "kind": self.kind[m],
                    "frequency_rad_s": self.frequencies_rad_s[:, m],
                    "log_dec": self.log_dec[:, m],
                }
                for m in range(len(self.whirl))
            ],
            "critical_speeds": [c.to_dict() for c in self.critical_speeds],
        }

    def plot_axes(self, ax_f: Any, ax_d: Any, style: str = "-", label: str | None = None) -> None:
        colors = {"forward": "tab:red", "backward": "tab:blue"}
        for m in range(len(self.whirl)):
            kw = dict(color=colors[self.whirl[m]], ls=style, lw=1.0)
            ax_f.plot(self.speeds_rad_s, self.frequencies_rad_s[:, m], **kw)
            ax_d.plot(self.speeds_rad_s, self.log_dec[:, m], **kw)
        for c in self.critical_speeds:
            ax_f.plot(c.speed_rad_s, c.speed_rad_s, "ko", ms=4)
            ax_f.annotate(
                f"{c.kind[0]}{c.index}: {c.speed_rad_s:.0f}",
                (c.speed_rad_s, c.speed_rad_s),
                textcoords="offset points",
                xytext=(5, -10),
                fontsize=7,
            )
        ax_f.plot([], [], "k", ls=style, label=label or self.label)


def plot_campbell(results: list[CampbellResult], path_stem: str | Path, pdf: bool = False) -> list[Path]:
    """Campbell diagram (frequency and log decrement) of one or more models.

    Parameters
    ----------
    results
        The analyses to draw, one line style each (first solid).
    path_stem
        The figure's path without suffix.
    pdf
        Write a PDF beside the PNG.

    Returns
    -------
    list of Path
        The files written: damped natural frequency (rad/s) and log decrement
        against rotor speed (rad/s), the critical speeds marked.
    """
    import matplotlib.pyplot as plt

    fig, (ax_f, ax_d) = plt.subplots(2, 1, figsize=(7, 8), sharex=True, gridspec_kw={"height_ratios": [3, 1.4]})
    styles = ["-", "--", ":"]
    for r, st in zip(results, styles):
        r.plot_axes(ax_f, ax_d, st)
    sp = results[0].speeds_rad_s
    ax_f.plot(sp, sp, "k-", lw=0.6, label="1x")
    ax_f.plot([], [], color="tab:red", label="forward")
    ax_f.plot([], [], color="tab:blue", label="backward")
    ax_f.set_ylabel("damped natural frequency (rad/s)")
    ax_f.set_ylim(0, max(float(np.nanmax(r.frequencies_rad_s)) for r in results) * 1.05)
    ax_f.legend(fontsize=8, loc="upper left")
    ax_f.grid(True, alpha=0.3)
    ax_d.set_ylabel("log decrement (-)")
    ax_d.set_xlabel("rotor speed (rad/s)")
    ax_d.set_yscale("symlog", linthresh=0.01)
    ax_d.grid(True, alpha=0.3)
    fig.suptitle("Campbell diagram")
    return save_figure(fig, path_stem, pdf)


def _listing_order(freqs: np.ndarray) -> np.ndarray:
    """Modes by frequency at the first speed, ties by the frequency at the next.

    A pair repeated at the first speed (isotropic bearings at rest) splits
    with speed into a forward and a backward mode; which of the two the
    tracking meets first is decided by rounding, so the pair is listed by
    where it goes.
    """
    f0 = freqs[0]
    nxt = freqs[min(1, len(freqs) - 1)]
    o = np.argsort(f0)
    group = np.concatenate([[0], np.cumsum(np.diff(f0[o]) > 1e-6 * np.abs(f0[o][1:]))])
    return o[np.lexsort((nxt[o], group))]


def campbell(
    sys: LinearSystem | ClosedLoop,
    nodes_m: np.ndarray,
    speeds_rad_s: np.ndarray | list[float] | None = None,
    w_max_rad_s: float = 4000.0,
    label: str = "",
    tracking_cutoff_rad_s: float | None = TRACKING_CUTOFF_RAD_S,
) -> CampbellResult:
    """Track the modes of ``sys`` over speed and find its critical speeds.

    Parameters
    ----------
    sys
        The linear loop (:func:`relev.analysis.closed_loop.closed_loop_over_speed`
        or a :class:`relev.model.linear_system.LinearSystem`).
    nodes_m
        Axial positions (m) of the FE nodes, for the mode kinds.
    speeds_rad_s
        The speed grid (rad/s); default 61 speeds over 0-3000 rad/s.
    w_max_rad_s
        Modes above this damped frequency (rad/s) at the first speed are not tracked.
    label
        The model's name in the figure and summary (default ``sys.kind``).
    tracking_cutoff_rad_s
        The tracking runs on ``sys`` truncated to its rotor modes below this
        frequency (rad/s; ``None``: on ``sys`` itself); each critical speed
        found there is refined on ``sys`` itself.

    Returns
    -------
    CampbellResult
        Damped frequencies (rad/s) and log decrements per speed and mode,
        whirl and kind per mode, the critical speeds.
    """
    speeds = np.linspace(0.0, 3000.0, 61) if speeds_rad_s is None else np.asarray(speeds_rad_s, dtype=float)
    tracked = sys if tracking_cutoff_rad_s is None else sys.truncated(tracking_cutoff_rad_s)
    lam0, shp0 = _modes(tracked, speeds[0], w_max_rad_s * 1.5)
    n_modes = int(np.sum(lam0.imag < w_max_rad_s))
    lam0, shp0 = lam0[:n_modes], shp0[:, :n_modes]
    freqs = np.full((len(speeds), n_modes), np.nan)
    ld = np.full((len(speeds), n_modes), np.nan)
    shapes = [shp0]
    lam_all = [lam0]
    for k, sp in enumerate(speeds):
        if k == 0:
            lam, shp = lam0, shp0
        else:
            lam_c, shp_c = _modes(tracked, sp, w_max_rad_s * 1.5)
            prev_lam, prev_shp = lam_all[-1], shapes[-1]
            cost = 1.0 - _mac(prev_shp, shp_c)
            cost += np.abs(prev_lam.imag[:, None] - lam_c.imag[None, :]) / np.maximum(prev_lam.imag[:, None], 1.0)
            rows, cols = linear_sum_assignment(cost)
            lam = prev_lam.copy()
            shp = prev_shp.copy()
            lam[rows] = lam_c[cols]
            shp[:, rows] = shp_c[:, cols]
            lam_all.append(lam)
            shapes.append(shp)
        freqs[k] = lam.imag
        ld[k] = -2.0 * np.pi * lam.real / lam.imag
    order = _listing_order(freqs)
    freqs, ld, shapes = freqs[:, order], ld[:, order], [s[:, order] for s in shapes]
    mid = len(speeds) // 2
    whirl = [whirl_of(shapes[mid][:, m]) for m in range(n_modes)]
    kind = ["rigid" if rigid_residual(shapes[0][:, m], nodes_m) < RIGID_RESIDUAL else "flexural" for m in range(n_modes)]
    crit = _critical_speeds(sys, speeds, freqs, shapes, whirl, kind, w_max_rad_s)
    return CampbellResult(label or sys.kind, speeds, freqs, ld, whirl, kind, crit)


def _critical_speeds(
    sys: LinearSystem | ClosedLoop,
    speeds: np.ndarray,
    freqs: np.ndarray,
    shapes: list[np.ndarray],
    whirl: list[str],
    kind: list[str],
    w_max: float,
) -> list[CriticalSpeed]:
    found = []
    for m in range(freqs.shape[1]):
        if whirl[m] != "forward":
            continue
        g = freqs[:, m] - speeds
        for k in np.nonzero(np.diff(np.sign(g)) != 0)[0]:
            x0 = speeds[k] - g[k] * (speeds[k + 1] - speeds[k]) / (g[k + 1] - g[k])
            ref = shapes[k][:, m]
            x, lam = _refine(sys, x0, ref, w_max)
            found.append((m, x, lam))
    found.sort(key=lambda t: t[1])
    out = []
    counters = {"rigid": 0, "flexural": 0}
    for m, x, lam in found:
        counters[kind[m]] += 1
        out.append(CriticalSpeed(kind[m], counters[kind[m]], "forward", float(x), float(-2 * np.pi * lam.real / lam.imag), m))
    return out


def _refine(sys: LinearSystem | ClosedLoop, x: float, ref_shape: np.ndarray, w_max: float) -> tuple[float, complex]:
    """Fixed point ``Omega = Im(lambda(Omega))`` of the mode resembling ``ref_shape``."""
    lam = complex(x, 0.0)
    for _ in range(30):
        lams, shps = _modes(sys, x, w_max * 1.5)
        j = int(np.argmax(_mac(ref_shape[:, None], shps)[0] - 1e-3 * np.abs(lams.imag - x) / x))
        lam = lams[j]
        if abs(lam.imag - x) < 1e-6 * x:
            break
        x = float(lam.imag)
    return x, lam
