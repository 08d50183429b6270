"""Unbalance at the disks (paper eqs. 2-4).

An unbalance mass ``m`` at radius ``e`` and phase ``phi`` on a disk gives, with
``theta = int Omega dt``,

``fx = m e (Omega^2 cos(theta + phi) + Omega' sin(theta + phi))``
``fy = m e (Omega^2 sin(theta + phi) - Omega' cos(theta + phi))``.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> rig = load_rig()
>>> ub = Unbalance.on_disks(rig, {"disk1": 13.5e-3})
>>> f = ub.phasor(build_rotor(rig), 100.0)
>>> round(float(abs(f).max()), 3)
4.725
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from relev.model.rig import Rig
from relev.model.rotor import Rotor


@dataclass(frozen=True)
class Unbalance:
    """Unbalance masses per disk (kg), their phases (rad) and common radius (m)."""

    disks: tuple[str, ...]
    masses_kg: tuple[float, ...]
    phases_rad: tuple[float, ...]
    radius_m: float

    @classmethod
    def on_disks(cls, rig: Rig, masses_kg: dict[str, float], phases_deg: dict[str, float] | None = None) -> Unbalance:
        names = tuple(masses_kg)
        known = {d.name for d in rig.disks}
        for n in names:
            if n not in known:
                raise ValueError(f"no disk named {n!r}; the rig has {sorted(known)}")
        ph = phases_deg or {}
        return cls(
            names,
            tuple(float(masses_kg[n]) for n in names),
            tuple(float(np.deg2rad(ph.get(n, 0.0))) for n in names),
            rig.unbalance_radius_m,
        )

    def scaled(self, factor: float) -> Unbalance:
        return Unbalance(self.disks, tuple(m * factor for m in self.masses_kg), self.phases_rad, self.radius_m)

    def subset(self, disks: tuple[str, ...]) -> Unbalance:
        keep = [i for i, d in enumerate(self.disks) if d in disks]
        return Unbalance(
            tuple(self.disks[i] for i in keep),
            tuple(self.masses_kg[i] for i in keep),
            tuple(self.phases_rad[i] for i in keep),
            self.radius_m,
        )

    def distribution(self, rotor: Rotor) -> tuple[np.ndarray, np.ndarray]:
        """``(n_dof, n_disks)`` maps of a unit x and a unit y force at each disk."""
        maps = [rotor.translation_map(d) for d in self.disks]
        return np.column_stack([m[0] for m in maps]), np.column_stack([m[1] for m in maps])

    def phasor(self, rotor: Rotor, speed_rad_s: float) -> np.ndarray:
        """Complex force vector ``F`` with ``f(t) = Re(F e^{j Omega t})`` at constant speed."""
        bx, by = self.distribution(rotor)
        me = np.array(self.masses_kg) * self.radius_m * np.exp(1j * np.array(self.phases_rad))
        return speed_rad_s**2 * (bx @ me - 1j * (by @ me))

    def force_xy(self, theta_rad: float, speed_rad_s: float, accel_rad_s2: float) -> tuple[np.ndarray, np.ndarray]:
        """Instantaneous (fx, fy) per disk, eq. 3 with the Omega' term."""
        a = theta_rad + np.array(self.phases_rad)
        me = np.array(self.masses_kg) * self.radius_m
        fx = me * (speed_rad_s**2 * np.cos(a) + accel_rad_s2 * np.sin(a))
        fy = me * (speed_rad_s**2 * np.sin(a) - accel_rad_s2 * np.cos(a))
        return fx, fy
