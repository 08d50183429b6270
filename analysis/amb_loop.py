"""Verification of the AMB loop on the full flexible rotor.

Per control axis, with the other three loops closed, the loop is broken at
the current command: ``L_j = 1/S_jj - 1`` where ``S = (I - K P)^-1`` is the
input sensitivity of the MIMO loop (plant ``P``: commands to axis
displacements, controller ``K``). Margins come from ``control.stability_margins``
on the frequency data; ISO 14839-3 zones from the peak of ``|S_jj|``.
Closed-loop stability is checked on the eigenvalues of the assembled state
space, every mode, over the speed range.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> rig = load_rig()
>>> res = analyse_amb_loop(rig, build_rotor(rig), margin_speeds=(0.0,),
...                        stability_speeds=(0.0,), n_freq=400)
>>> res.stable
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import control as ct
import numpy as np

from relev.model.amb import linearisation
from relev.model.controller import bearing_impedance, controller_frequency_response
from relev.model.linear_system import amb_plant, controlled_system, frequency_response
from relev.model.output import save_figure
from relev.model.rig import Rig
from relev.model.rotor import Rotor

ISO_14839_3_LIMITS = ((3.0, "A"), (4.0, "B"), (5.0, "C"))


def iso_zone(peak_sensitivity: float) -> str:
    """ISO 14839-3 zone of a peak sensitivity (A < 3, B < 4, C < 5, else D)."""
    for limit, zone in ISO_14839_3_LIMITS:
        if peak_sensitivity < limit:
            return zone
    return "D"


def axis_names(rig: Rig) -> list[str]:
    return [f"{s.name}{a:+g}" for s in rig.amb.stations for a in rig.amb.axis_angles_from_vertical_deg]


@dataclass
class AxisMargins:
    """One AMB axis's loop, broken at its current command with the other loops closed.

    Gain margins up and down (dB), phase margin (deg), the crossover
    frequencies (rad/s), the peak of the input sensitivity ``|S_jj|`` (-) and
    where it is (rad/s), and its ISO 14839-3 zone, at ``speed_rad_s`` (rad/s).
    """

    axis: str
    speed_rad_s: float
    gain_margin_db: float
    gain_reduction_margin_db: float
    phase_margin_deg: float
    phase_crossover_rad_s: float
    gain_crossover_rad_s: float
    peak_sensitivity: float
    peak_sensitivity_rad_s: float
    iso_zone: str


@dataclass
class StabilityPoint:
    """The closed loop's eigenvalues at one speed (rad/s): the largest real part
    (1/s), the least damping ratio (-) and that mode's frequency (rad/s)."""

    speed_rad_s: float
    max_real_part_per_s: float
    min_damping_ratio: float
    least_damped_frequency_rad_s: float


@dataclass
class AmbLoopResult:
    """Designed loop, equivalent coefficients, margins and stability.

    Attributes
    ----------
    ki_n_a, kx_n_m : float
        Force-current (N/A) and negative force-displacement (N/m) factors at the centre.
    w_rad_s : ndarray
        The frequency grid (rad/s).
    k_eq_n_m, c_eq_n_s_m : ndarray
        Equivalent stiffness (N/m) and damping (N s/m) of one closed axis over ``w_rad_s``.
    sensitivity, loop : dict
        Speed (rad/s) -> ``(n_freq, n_axes)`` input sensitivity and broken-loop responses (-).
    margins : list of AxisMargins
        Per axis and margin speed.
    stability : list of StabilityPoint
        Per speed (rad/s): the largest real part of the closed-loop eigenvalues
        (1/s) and the least damping ratio (-).
    """

    rig: Rig
    ki_n_a: float
    kx_n_m: float
    w_rad_s: np.ndarray
    k_eq_n_m: np.ndarray
    c_eq_n_s_m: np.ndarray
    controller_response: np.ndarray
    sensitivity: dict[float, np.ndarray]
    loop: dict[float, np.ndarray]
    margins: list[AxisMargins]
    stability: list[StabilityPoint]
    axes: list[str] = field(default_factory=list)

    @property
    def stable(self) -> bool:
        """Every closed-loop eigenvalue in the left half-plane at every stability speed."""
        return all(p.max_real_part_per_s < 0.0 for p in self.stability)

    @property
    def worst_peak_sensitivity(self) -> float:
        """The largest peak of ``|S_jj|`` (-) over the axes and margin speeds."""
        return max(m.peak_sensitivity for m in self.margins)

    def equivalent_at(self, w_rad_s: float) -> tuple[float, float]:
        h = bearing_impedance(self.rig.amb, self.rig.controller, np.array([w_rad_s]), self.ki_n_a, self.kx_n_m)
        return float(h.real[0]), float(h.imag[0] / w_rad_s)

    def to_dict(self) -> dict[str, Any]:
        g = self.rig.controller
        w0 = g.design_frequency_rad_s
        k0, c0 = self.equivalent_at(w0)
        pick = np.unique(np.geomspace(10.0, self.w_rad_s[-1], 25).round(1))
        h = bearing_impedance(self.rig.amb, g, pick, self.ki_n_a, self.kx_n_m)
        return {
            "rig_hash": self.rig.hash,
            "gains": {
                "proportional_a_m": g.proportional_a_m,
                "integral_a_m_s": g.integral_a_m_s,
                "derivative_a_s_m": g.derivative_a_s_m,
                "derivative_filter_hz": g.derivative_filter_hz,
                "lead_zero_hz": g.lead_zero_hz,
                "lead_pole_hz": g.lead_pole_hz,
                "sensor_filter_hz": g.sensor_filter_hz,
                "actuator_bandwidth_hz": self.rig.amb.actuator_bandwidth_hz,
            },
            "linearisation": {"ki_n_a": self.ki_n_a, "kx_n_m": self.kx_n_m},
            "design": {
                "frequency_rad_s": w0,
                "target_stiffness_n_m": self.rig.amb.equivalent_stiffness_n_m,
                "target_damping_n_s_m": self.rig.amb.equivalent_damping_n_s_m,
                "k_eq_n_m": k0,
                "c_eq_n_s_m": c0,
                "stiffness_error": k0 / self.rig.amb.equivalent_stiffness_n_m - 1.0,
                "damping_error": c0 / self.rig.amb.equivalent_damping_n_s_m - 1.0,
            },
            "equivalent_vs_frequency": [
                {"w_rad_s": float(wk), "k_eq_n_m": float(hk.real), "c_eq_n_s_m": float(hk.imag / wk)} for wk, hk in zip(pick, h)
            ],
            "axes": [m.__dict__ for m in self.margins],
            "worst_peak_sensitivity": self.worst_peak_sensitivity,
            "worst_iso_zone": iso_zone(self.worst_peak_sensitivity),
            "closed_loop_stable": self.stable,
            "stability": [p.__dict__ for p in self.stability],
        }

    def plot(self, out_dir: str | Path, pdf: bool = False) -> list[Path]:
        """Bode, sensitivity, Nyquist and equivalent-coefficient figures in ``out_dir``.

        Returns
        -------
        list of Path
            ``amb_bode``, ``amb_sensitivity``, ``amb_nyquist`` and
            ``amb_equivalent`` (PNG, and PDF with ``pdf``): frequencies in
            rad/s, the controller in A/m, |S| in dB, k_eq in N/m, c_eq in N s/m.
        """
        import matplotlib.pyplot as plt

        out = Path(out_dir)
        w = self.w_rad_s
        speeds = sorted(self.sensitivity)
        files: list[Path] = []

        fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        ax[0].loglog(w, np.abs(self.controller_response), label="controller |C| (A/m)")
        for j, name in enumerate(self.axes):
            ax[0].loglog(w, np.abs(self.loop[speeds[0]][:, j]) * 1e4, lw=0.8, label=f"loop |L| x1e4, axis {name}")
        ax[0].set_ylabel("magnitude")
        ax[0].legend(fontsize=7)
        ax[0].grid(True, which="both", alpha=0.3)
        ax[1].semilogx(w, np.degrees(np.angle(self.controller_response)), label="controller")
        ax[1].semilogx(w, np.degrees(np.angle(self.loop[speeds[0]][:, 0])), lw=0.8, label=f"loop axis {self.axes[0]}")
        ax[1].set_ylabel("phase (deg)")
        ax[1].set_xlabel("frequency (rad/s)")
        ax[1].legend(fontsize=7)
        ax[1].grid(True, which="both", alpha=0.3)
        fig.suptitle(f"AMB loop Bode, speed {speeds[0]:g} rad/s")
        files += save_figure(fig, out / "amb_bode", pdf)

        fig, ax = plt.subplots(figsize=(7, 4))
        for sp in speeds:
            for j, name in enumerate(self.axes):
                ax.semilogx(w, 20 * np.log10(np.abs(self.sensitivity[sp][:, j])), lw=0.8, label=f"{name}, {sp:g} rad/s")
        for limit, zone in ISO_14839_3_LIMITS:
            ax.axhline(20 * np.log10(limit), color="k", ls="--", lw=0.6)
            ax.text(w[0], 20 * np.log10(limit) + 0.2, f"zone {zone}/{chr(ord(zone) + 1)}", fontsize=7)
        ax.set_xlabel("frequency (rad/s)")
        ax.set_ylabel("|S| (dB)")
        ax.set_title("Input sensitivity per axis (ISO 14839-3)")
        ax.legend(fontsize=6, ncol=2)
        ax.grid(True, which="both", alpha=0.3)
        files += save_figure(fig, out / "amb_sensitivity", pdf)

        fig, ax = plt.subplots(figsize=(6, 6))
        for j, name in enumerate(self.axes):
            lj = self.loop[speeds[0]][:, j]
            ax.plot(lj.real, lj.imag, lw=0.8, label=name)
            ax.plot(lj.real, -lj.imag, lw=0.5, ls=":", color=ax.lines[-1].get_color())
        t = np.linspace(0, 2 * np.pi, 200)
        ax.plot(-1 + np.cos(t) / 3, np.sin(t) / 3, "k--", lw=0.6, label="|S| = 3 circle")
        ax.plot([-1], [0], "r+", ms=10)
        ax.set_xlim(-4, 2)
        ax.set_ylim(-3, 3)
        ax.set_aspect("equal")
        ax.set_xlabel("Re L")
        ax.set_ylabel("Im L")
        ax.set_title(f"Nyquist of each axis loop, speed {speeds[0]:g} rad/s")
        ax.legend(fontsize=7)
        ax.grid(True, alpha=0.3)
        files += save_figure(fig, out / "amb_nyquist", pdf)

        fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        ax[0].semilogx(w, self.k_eq_n_m / 1e5)
        ax[0].axhline(self.rig.amb.equivalent_stiffness_n_m / 1e5, color="k", ls="--", lw=0.6)
        ax[0].set_ylabel("k_eq (1e5 N/m)")
        ax[0].set_ylim(-10, 40)
        ax[1].semilogx(w, self.c_eq_n_s_m)
        ax[1].axhline(self.rig.amb.equivalent_damping_n_s_m, color="k", ls="--", lw=0.6)
        ax[1].set_ylim(-2000, 5000)
        ax[1].set_ylabel("c_eq (N s/m)")
        ax[1].set_xlabel("frequency (rad/s)")
        for a in ax:
            a.axvline(self.rig.controller.design_frequency_rad_s, color="r", lw=0.6)
            a.grid(True, which="both", alpha=0.3)
        fig.suptitle("Equivalent bearing coefficients of one closed axis")
        files += save_figure(fig, out / "amb_equivalent", pdf)
        return files


def _margins(loop: np.ndarray, w: np.ndarray) -> tuple[float, float, float, float, float]:
    """Upper and lower gain margins (dB), phase margin (deg) and crossovers.

    The AMB plant is open-loop unstable, so the loop has a lower gain margin
    (how far the gain may drop) besides the usual upper one; both come from
    all phase crossovers that ``control.stability_margins`` returns.
    """
    gms, pms, _, wpcs, wgcs, _ = ct.stability_margins(ct.frd(loop, w), returnall=True)
    gms, wpcs = np.atleast_1d(gms), np.atleast_1d(wpcs)
    up = gms[gms > 1.0]
    lo = gms[(gms < 1.0) & (gms > 0.0)]
    upper = float(20 * np.log10(up.min())) if up.size else float("inf")
    lower = float(-20 * np.log10(lo.max())) if lo.size else float("inf")
    pms, wgcs = np.atleast_1d(pms), np.atleast_1d(wgcs)
    k = int(np.argmin(np.abs(pms))) if pms.size else -1
    pm = float(pms[k]) if k >= 0 else float("inf")
    wgc = float(wgcs[k]) if k >= 0 else float("nan")
    kp = int(np.argmin(np.abs(20 * np.log10(gms)))) if gms.size else -1
    wpc = float(wpcs[kp]) if kp >= 0 else float("nan")
    return upper, lower, pm, wpc, wgc


def analyse_amb_loop(
    rig: Rig,
    rotor: Rotor,
    margin_speeds: tuple[float, ...] = (0.0, 840.0, 3000.0),
    stability_speeds: tuple[float, ...] | np.ndarray | None = None,
    n_freq: int = 3000,
    w_max_rad_s: float = 1e5,
) -> AmbLoopResult:
    """Margins, sensitivities and closed-loop stability of the designed loop.

    Parameters
    ----------
    rig, rotor
        The rig (AMB data, controller gains) and its FE (or reduced) rotor.
    margin_speeds
        Rotor speeds (rad/s) at which each axis's margins and sensitivity are taken.
    stability_speeds
        Rotor speeds (rad/s) at which the closed loop's eigenvalues are checked
        (default: 31 from 0 to 3000 rad/s).
    n_freq, w_max_rad_s
        The logarithmic frequency grid: ``n_freq`` points from 10 rad/s to ``w_max_rad_s``.

    Returns
    -------
    AmbLoopResult
    """
    ki, kx = linearisation(rig.amb)
    w = np.geomspace(10.0, w_max_rad_s, n_freq)
    kc = controller_frequency_response(rig.controller, w)
    h = bearing_impedance(rig.amb, rig.controller, w, ki, kx)
    plant = amb_plant(rotor, rig)
    names = axis_names(rig)
    na = len(names)
    sens: dict[float, np.ndarray] = {}
    loops: dict[float, np.ndarray] = {}
    margins: list[AxisMargins] = []
    for sp in margin_speeds:
        p = frequency_response(plant.A(sp), plant.B_current, plant.axis_sensors, w)
        s_in = np.linalg.inv(np.eye(na)[None] - kc[:, None, None] * p)
        sjj = np.einsum("wjj->wj", s_in)
        lj = 1.0 / sjj - 1.0
        sens[float(sp)] = sjj
        loops[float(sp)] = lj
        for j, name in enumerate(names):
            upper, lower, pm, wpc, wgc = _margins(lj[:, j], w)
            k = int(np.argmax(np.abs(sjj[:, j])))
            peak = float(np.abs(sjj[k, j]))
            margins.append(
                AxisMargins(
                    axis=name,
                    speed_rad_s=float(sp),
                    gain_margin_db=upper,
                    gain_reduction_margin_db=lower,
                    phase_margin_deg=pm,
                    phase_crossover_rad_s=wpc,
                    gain_crossover_rad_s=wgc,
                    peak_sensitivity=peak,
                    peak_sensitivity_rad_s=float(w[k]),
                    iso_zone=iso_zone(peak),
                )
            )
    cl = controlled_system(rotor, rig)
    stab = []
    for sp in np.linspace(0.0, 3000.0, 31) if stability_speeds is None else stability_speeds:
        ev = np.linalg.eigvals(cl.A(float(sp)))
        osc = ev[np.abs(ev.imag) > 1e-6]
        zeta = -osc.real / np.abs(osc)
        k = int(np.argmin(zeta))
        stab.append(StabilityPoint(float(sp), float(ev.real.max()), float(zeta[k]), float(abs(osc[k].imag))))
    return AmbLoopResult(rig, ki, kx, w, h.real, h.imag / w, kc, sens, loops, margins, stab, names)
