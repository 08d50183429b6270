"""Steady unbalance response at the TDBs over speed (the paper's Figure 2).

For each speed ``Omega``, the closed loop of
:mod:`relev.analysis.closed_loop` at that speed is evaluated by
``control.frequency_response`` at ``w = Omega``, from its disk-force inputs
to its TDB displacement outputs, and the orbit's largest radius is taken at
each TDB station. The paper uses the linearised equivalent coefficients
(``bearing="equivalent"``); the designed loop (``bearing="controller"``) is
offered for comparison.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> rig = load_rig()
>>> cases = figure2_cases(rig)
>>> [c.name for c in cases]
['disk1', 'disk1-2', 'disk1-3']
>>> res = unbalance_response(build_rotor(rig), rig, cases[:1], [800.0, 840.0])
>>> res.amplitude_m[cases[0].name]["tdb_A"].shape
(2,)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import control as ct
import numpy as np

from relev.analysis.closed_loop import closed_loop_over_speed, force_inputs
from relev.model.linear_system import orbit_semi_major
from relev.model.output import save_figure
from relev.model.rig import Rig
from relev.model.rotor import Rotor
from relev.model.unbalance import Unbalance

FIGURE2_MASS_KG = 13.5e-3


@dataclass(frozen=True)
class UnbalanceCase:
    name: str
    unbalance: Unbalance


def figure2_cases(rig: Rig, mass_kg: float = FIGURE2_MASS_KG) -> list[UnbalanceCase]:
    """13.5 g in phase on Disk 1, on Disks 1-2, and on all disks.

    Parameters
    ----------
    rig
        Its disks, and the unbalance radius (m).
    mass_kg
        The unbalance mass on each loaded disk (kg).

    Returns
    -------
    list of UnbalanceCase
        ``disk1``, ``disk1-2``, ``disk1-3``, ...: one per number of loaded disks.
    """
    names = [d.name for d in rig.disks]
    out = []
    for k in range(1, len(names) + 1):
        label = "disk1" if k == 1 else f"disk1-{k}"
        out.append(UnbalanceCase(label, Unbalance.on_disks(rig, {n: mass_kg for n in names[:k]})))
    return out


def disk_forces(rig: Rig, unbalance: Unbalance, speed_rad_s: float) -> np.ndarray:
    """Complex disk forces (N) of an unbalance, in the order of the loop's force inputs.

    ``f(t) = Re(F e^{j Omega t})`` with ``Fx = Omega^2 m e e^{j phi}`` and
    ``Fy = -j Fx`` at each disk, as in :meth:`relev.model.unbalance.Unbalance.phasor`.

    Examples
    --------
    >>> from relev.model.rig import load_rig
    >>> rig = load_rig()
    >>> disk_forces(rig, Unbalance.on_disks(rig, {"disk2": 13.5e-3}), 100.0)[2:4].round(3)
    array([4.725+0.j   , 0.   -4.725j])
    """
    out = np.zeros(len(force_inputs(rig)), dtype=complex)
    names = [d.name for d in rig.disks]
    me = np.array(unbalance.masses_kg) * unbalance.radius_m * np.exp(1j * np.array(unbalance.phases_rad))
    for disk, f in zip(unbalance.disks, speed_rad_s**2 * me):
        k = 2 * names.index(disk)
        out[k] += f
        out[k + 1] += -1j * f
    return out


def bands_above(speeds: np.ndarray, amplitude: np.ndarray, threshold: float) -> list[tuple[float, float]]:
    """Speed intervals where ``amplitude > threshold``, ends interpolated."""
    above = amplitude > threshold
    out = []
    k = 0
    n = len(speeds)
    while k < n:
        if not above[k]:
            k += 1
            continue
        j = k
        while j + 1 < n and above[j + 1]:
            j += 1

        def cross(a: int, b: int) -> float:
            return float(speeds[a] + (threshold - amplitude[a]) * (speeds[b] - speeds[a]) / (amplitude[b] - amplitude[a]))

        lo = float(speeds[k]) if k == 0 else cross(k - 1, k)
        hi = float(speeds[j]) if j == n - 1 else cross(j, j + 1)
        out.append((lo, hi))
        k = j + 1
    return out


@dataclass
class UnbalanceResponse:
    """Orbit radius (semi-major axis) at each station versus speed, per case.

    Attributes
    ----------
    speeds_rad_s : ndarray
        Rotor speeds (rad/s).
    amplitude_m : dict
        Case name -> station (``tdb_A``) -> orbit radius (m) at each speed.
    bearing : str
        ``"equivalent"`` or ``"controller"``.
    clearance_m : float
        The TDB radial clearance (m).
    """

    speeds_rad_s: np.ndarray
    amplitude_m: dict[str, dict[str, np.ndarray]]
    bearing: str
    clearance_m: float

    def to_dict(self) -> dict[str, Any]:
        """Per case and station: the peak radius (m), its speed (rad/s) and the
        speed bands (rad/s) where the radius exceeds the clearance."""
        cases = {}
        for case, stations in self.amplitude_m.items():
            cases[case] = {}
            for st, a in stations.items():
                k = int(np.argmax(a))
                cases[case][st] = {
                    "peak_amplitude_m": float(a[k]),
                    "peak_speed_rad_s": float(self.speeds_rad_s[k]),
                    "bands_above_clearance_rad_s": bands_above(self.speeds_rad_s, a, self.clearance_m),
                }
        return {"bearing": self.bearing, "tdb_clearance_m": self.clearance_m, "cases": cases}

    def plot(self, path_stem: str | Path, pdf: bool = False) -> list[Path]:
        """Two panels as the paper's Figure 2: (a) TDB-A, (b) TDB-B, radial
        displacement (mm) against rotor speed (rad/s), with the clearance.

        Returns
        -------
        list of Path
            ``<path_stem>.png`` (and ``.pdf`` with ``pdf``).
        """
        import matplotlib.pyplot as plt

        stations = list(next(iter(self.amplitude_m.values())))
        fig, axes = plt.subplots(len(stations), 1, figsize=(7, 3.2 * len(stations)), sharex=True)
        top = 4.0 * self.clearance_m * 1e3
        for ax, st, tag in zip(np.atleast_1d(axes), stations, "abcdef"):
            for case, data in self.amplitude_m.items():
                a = data[st] * 1e3
                (line,) = ax.plot(self.speeds_rad_s, a, label=case.replace("disk", "Disk "))
                k = int(np.argmax(a))
                if a[k] > top:
                    # a nearly undamped peak would flatten the rest of the figure
                    ax.annotate(
                        f"peak {a[k]:.1f} mm",
                        (self.speeds_rad_s[k], top),
                        fontsize=7,
                        color=line.get_color(),
                        xytext=(4, -12),
                        textcoords="offset points",
                    )
            ax.set_ylim(0, top)
            ax.axhline(self.clearance_m * 1e3, color="k", ls="--", lw=0.7, label="TDB clearance")
            ax.set_ylabel("radial displacement (mm)")
            ax.set_title(f"({tag}) {st.replace('tdb_', 'TDB-')}", fontsize=10)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
        np.atleast_1d(axes)[-1].set_xlabel("rotor speed (rad/s)")
        fig.suptitle(f"Steady unbalance response, 13.5 g at 35 mm ({self.bearing} AMB model)")
        fig.tight_layout()
        return save_figure(fig, path_stem, pdf)


def unbalance_response(
    rotor: Rotor,
    rig: Rig,
    cases: list[UnbalanceCase],
    speeds_rad_s: np.ndarray | list[float],
    bearing: str = "equivalent",
    stations: tuple[str, ...] | None = None,
) -> UnbalanceResponse:
    """Steady orbit radius at TDB stations (default: every TDB) for each case.

    Parameters
    ----------
    rotor, rig
        The FE (or reduced) rotor and its rig.
    cases
        The unbalances (kg at the rig's radius, m), e.g. :func:`figure2_cases`.
    speeds_rad_s
        Rotor speeds (rad/s); the unbalance force grows with their square.
    bearing
        ``"equivalent"``: the paper's ``k_me``, ``c_me`` springs and dampers on
        every axis; ``"controller"``: the designed loop
        (:func:`relev.analysis.closed_loop.closed_loop`).
    stations
        TDB station names such as ``"tdb_A"``, the loop's displacement outputs.

    Returns
    -------
    UnbalanceResponse
        The orbit radius (m) per case, station and speed.
    """
    speeds = np.asarray(speeds_rad_s, dtype=float)
    stations = stations or tuple(f"tdb_{s.name}" for s in rig.tdb.stations)
    known = [f"tdb_{s.name}" for s in rig.tdb.stations]
    if not set(stations) <= set(known):
        raise ValueError(f"stations must be among {known}, not {list(stations)}")
    loop = closed_loop_over_speed(rotor, rig, bearing)
    outputs = [f"{st}_{c}" for st in stations for c in ("x", "y")]
    inputs = force_inputs(rig)
    unit = np.column_stack([disk_forces(rig, c.unbalance, 1.0) for c in cases])
    amp: dict[str, dict[str, np.ndarray]] = {c.name: {st: np.zeros(len(speeds)) for st in stations} for c in cases}
    for k, w in enumerate(speeds):
        g = ct.frequency_response(loop.at(w, inputs, outputs), [w], squeeze=False).complex[:, :, 0]
        # the unbalance forces grow with the square of the speed
        y = g @ (w**2 * unit)
        for i, st in enumerate(stations):
            r = orbit_semi_major(y[2 * i], y[2 * i + 1])
            for c, rk in zip(cases, r):
                amp[c.name][st][k] = rk
    return UnbalanceResponse(speeds, amp, bearing, rig.tdb.clearance_m)
