"""The ``[unbalance]`` and ``[disturbance]`` tables of scenario, case and sweep files.

Every input file that excites the rotor says so with the same two tables,
read here::

    [unbalance]
    disks = ["disk1", "disk2", "disk3"]
    mass_kg = 22.0e-3                  # on each disk; or masses_kg = [...], one per disk
    phases_deg = [-10.0, 0.0, 10.0]    # optional; 0 on every disk by default

    [disturbance]                      # [[disturbance]] in a scenario, which may have several
    station = "disk2"
    force_n = 600.0
    start_s = 0.2
    duration_s = 0.1
    direction_deg = 90.0               # from +x towards +y; optional, 0 by default
    rotating = false                   # optional: turns with the spin from that phase

The unbalance masses sit at the rig's unbalance radius
(``[unbalance] radius_m`` of the rig file). A sweep's grid gives the mass and
the disks of each point, so its ``[unbalance]`` table holds only the phases.

Examples
--------
>>> from relev.model.config import Table
>>> table = {"disks": ["disk1", "disk3"], "mass_kg": 0.01, "phases_deg": [-10.0, 10.0]}
>>> spec = read_unbalance(Table(table, "f.toml", "unbalance"))
>>> spec.masses_kg, spec.phases_deg
((0.01, 0.01), (-10.0, 10.0))
>>> spec.scaled(2.0).masses_kg
(0.02, 0.02)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from relev.model.config import ConfigError, Table
from relev.model.rig import Rig
from relev.model.simulation.inputs import Disturbance
from relev.model.unbalance import Unbalance


@dataclass(frozen=True)
class UnbalanceSpec:
    """Unbalance masses (kg) and phases (deg) per disk, as a file gives them."""

    disks: tuple[str, ...]
    masses_kg: tuple[float, ...]
    phases_deg: tuple[float, ...]

    @classmethod
    def uniform(cls, disks: tuple[str, ...], mass_kg: float, phases_deg: tuple[float, ...] | None = None) -> UnbalanceSpec:
        """The same mass on each disk; phases default to 0."""
        return cls(tuple(disks), (float(mass_kg),) * len(disks), tuple(phases_deg or (0.0,) * len(disks)))

    @property
    def mass_per_disk_kg(self) -> float:
        """The largest mass on one disk (the study's label: '22 g per disk')."""
        return max(self.masses_kg, default=0.0)

    @property
    def masses(self) -> dict[str, float]:
        return dict(zip(self.disks, self.masses_kg))

    @property
    def phases(self) -> dict[str, float]:
        return dict(zip(self.disks, self.phases_deg))

    @property
    def label(self) -> str:
        """Disks joined by '+', as tables and trajectory metadata name them."""
        return "+".join(self.disks)

    def unbalance(self, rig: Rig) -> Unbalance:
        """The forcing on ``rig``, at its unbalance radius.

        Returns
        -------
        relev.model.unbalance.Unbalance
            The masses (kg) at the rig's unbalance radius (m) on the disks,
            with their phases; the force grows with the square of the speed.
        """
        return Unbalance.on_disks(rig, self.masses, self.phases)

    def scaled(self, factor: float) -> UnbalanceSpec:
        return UnbalanceSpec(self.disks, tuple(m * factor for m in self.masses_kg), self.phases_deg)

    def check(self, rig: Rig, path: str | Path, key: str = "unbalance.disks") -> None:
        """Refuse disks the rig does not have."""
        known = {d.name for d in rig.disks}
        for d in self.disks:
            if d not in known:
                raise ConfigError(path, key, f"no disk {d!r} on rig {rig.name!r} (has {', '.join(sorted(known))})")


def read_phases(t: Table, n_disks: int) -> tuple[float, ...]:
    return tuple(t.numbers("phases_deg", [0.0] * n_disks, length=n_disks))


def read_unbalance(t: Table, rig: Rig | None = None, mass_optional: bool = False) -> UnbalanceSpec:
    """An ``[unbalance]`` table (the caller finishes the table's parent).

    ``mass_optional``: the mass may be left out (a sweep's grid gives it);
    it is then 0 in the spec.
    """
    disks = tuple(t.strings("disks"))
    if not disks:
        raise t.error("disks", "name at least one disk")
    if len(set(disks)) != len(disks):
        raise t.error("disks", "a disk is named twice")
    if t.has("masses_kg"):
        if t.has("mass_kg"):
            raise t.error("mass_kg", "give mass_kg (each disk) or masses_kg (one per disk), not both")
        masses = tuple(t.numbers("masses_kg", length=len(disks)))
        if any(m < 0 for m in masses):
            raise t.error("masses_kg", "unbalance masses must not be negative")
    elif mass_optional and not t.has("mass_kg"):
        masses = (0.0,) * len(disks)
    else:
        masses = (t.positive("mass_kg"),) * len(disks)
    spec = UnbalanceSpec(disks, masses, read_phases(t, len(disks)))
    t.finish()
    if rig is not None:
        spec.check(rig, t.path, t.key("disks"))
    return spec


def read_disturbance(t: Table, rig: Rig | None = None) -> Disturbance:
    """A ``[disturbance]`` table (or one entry of ``[[disturbance]]``)."""
    d = Disturbance(
        t.string("station"),
        t.positive("force_n"),
        t.nonnegative("start_s"),
        t.positive("duration_s"),
        t.number("direction_deg", 0.0),
        t.boolean("rotating", False),
    )
    t.finish()
    if rig is not None:
        stations = rig.station_positions()
        if d.station not in stations:
            raise t.error("station", f"no station {d.station!r} (has {', '.join(sorted(stations))})")
    return d
