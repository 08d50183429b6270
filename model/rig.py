"""The rig as data: one TOML file describes shaft, bodies, AMBs, TDBs, controller.

The default rig is ``model/rigs/bath.toml`` (the paper's test rig). All values
inside relev are SI; the file's keys carry their unit in the name. Values the
paper does not give are listed, with their reason, in the file's
``[assumptions]`` table, whose keys must name real keys of the file.

Examples
--------
>>> from relev.model.rig import load_rig
>>> rig = load_rig()
>>> rig.name, round(rig.shaft_length_m, 3), len(rig.disks)
('bath', 0.8, 3)
>>> round(rig.assembly_mass_kg(), 1)
10.0
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from relev.model.config import ConfigError, Table, read_toml
from relev.model.output import portable_path
from relev.model.rig_parts import (
    AmbParams,
    Body,
    ControllerGains,
    Material,
    ShaftSection,
    TdbParams,
    annulus_body,
    stations,
)

DEFAULT_RIG = Path(__file__).parent / "rigs" / "bath.toml"


@dataclass(frozen=True)
class Rig:
    """A fully resolved, validated rig (SI units)."""

    name: str
    description: str
    path: str
    sha256: str
    material: Material
    sections: tuple[ShaftSection, ...]
    disks: tuple[Body, ...]
    laminations: tuple[Body, ...]
    sleeves: tuple[Body, ...]
    amb: AmbParams
    controller: ControllerGains
    tdb: TdbParams
    max_element_length_m: float
    internal_damping_s: float
    stated_assembly_mass_kg: float
    assembly_mass_tolerance_kg: float
    unbalance_radius_m: float
    max_speed_rad_s: float
    assumptions: dict[str, str] = field(default_factory=dict)

    @property
    def shaft_length_m(self) -> float:
        return self.sections[-1].end_m

    @property
    def bodies(self) -> tuple[Body, ...]:
        return self.disks + self.laminations + self.sleeves

    @property
    def hash(self) -> str:
        """Short content hash of the rig file, carried in every result."""
        return self.sha256[:12]

    def shaft_mass_kg(self) -> float:
        rho = self.material.density_kg_m3
        return sum(
            rho * math.pi / 4 * (s.outer_diameter_m**2 - s.inner_diameter_m**2) * (s.end_m - s.start_m) for s in self.sections
        )

    def assembly_mass_kg(self) -> float:
        return self.shaft_mass_kg() + sum(b.mass_kg for b in self.bodies)

    def shaft_radius_at(self, z_m: float) -> float:
        for s in self.sections:
            if s.start_m <= z_m <= s.end_m:
                return s.outer_diameter_m / 2
        raise ValueError(f"position {z_m} m is outside the shaft")

    def station_positions(self) -> dict[str, float]:
        """Named force/sensor stations: disks, AMBs and TDBs."""
        out = {d.name: d.position_m for d in self.disks}
        out.update({f"amb_{s.name}": s.position_m for s in self.amb.stations})
        out.update({f"tdb_{s.name}": s.position_m for s in self.tdb.stations})
        return out

    def to_dict(self) -> dict[str, Any]:
        """The resolved rig in SI units, as printed by ``relev rig --json``."""

        def body(b: Body) -> dict[str, Any]:
            return {
                "name": b.name,
                "kind": b.kind,
                "position_m": b.position_m,
                "mass_kg": b.mass_kg,
                "polar_inertia_kg_m2": b.polar_kg_m2,
                "diametral_inertia_kg_m2": b.diametral_kg_m2,
                "length_m": b.length_m,
                "outer_radius_m": b.outer_radius_m,
                "inner_radius_m": b.inner_radius_m,
            }

        a, t, c = self.amb, self.tdb, self.controller
        return {
            "name": self.name,
            "description": self.description,
            "file": portable_path(self.path) if self.path else self.path,
            "rig_hash": self.hash,
            "material": {
                "youngs_modulus_pa": self.material.youngs_modulus_pa,
                "shear_modulus_pa": self.material.shear_modulus_pa,
                "poisson_ratio": self.material.poisson_ratio,
                "density_kg_m3": self.material.density_kg_m3,
            },
            "shaft_sections": [
                {
                    "start_m": s.start_m,
                    "end_m": s.end_m,
                    "outer_diameter_m": s.outer_diameter_m,
                    "inner_diameter_m": s.inner_diameter_m,
                }
                for s in self.sections
            ],
            "shaft_mass_kg": self.shaft_mass_kg(),
            "lumped_bodies": [body(b) for b in self.bodies],
            "assembly_mass_kg": self.assembly_mass_kg(),
            "stated_assembly_mass_kg": self.stated_assembly_mass_kg,
            "unbalance_radius_m": self.unbalance_radius_m,
            "max_speed_rad_s": self.max_speed_rad_s,
            "amb": {
                "force_coefficient_n_m2_a2": a.force_coefficient_n_m2_a2,
                "clearance_m": a.clearance_m,
                "capacity_per_axis_n": a.capacity_per_axis_n,
                "bias_current_a": a.bias_current_a,
                "actuator_bandwidth_hz": a.actuator_bandwidth_hz,
                "axis_angles_from_vertical_deg": list(a.axis_angles_from_vertical_deg),
                "equivalent_stiffness_n_m": a.equivalent_stiffness_n_m,
                "equivalent_damping_n_s_m": a.equivalent_damping_n_s_m,
                "stations": [{"name": s.name, "position_m": s.position_m} for s in a.stations],
            },
            "controller": {
                "proportional_a_m": c.proportional_a_m,
                "integral_a_m_s": c.integral_a_m_s,
                "derivative_a_s_m": c.derivative_a_s_m,
                "derivative_filter_hz": c.derivative_filter_hz,
                "lead_zero_hz": c.lead_zero_hz,
                "lead_pole_hz": c.lead_pole_hz,
                "sensor_filter_hz": c.sensor_filter_hz,
                "design_frequency_rad_s": c.design_frequency_rad_s,
            },
            "tdb": {
                "clearance_m": t.clearance_m,
                "width_m": t.width_m,
                "radius_m": t.radius_m,
                "support_stiffness_n_m": t.support_stiffness_n_m,
                "support_damping_n_s_m": t.support_damping_n_s_m,
                "moving_mass_kg": t.moving_mass_kg,
                "friction_coefficient": t.friction_coefficient,
                "actuator_bandwidth_hz": t.actuator_bandwidth_hz,
                "piezo_bandwidth_hz": t.piezo_bandwidth_hz,
                "stroke_radial_m": t.stroke_radial_m,
                "blocking_force_n": t.blocking_force_n,
                "stations": [{"name": s.name, "position_m": s.position_m} for s in t.stations],
            },
            "max_element_length_m": self.max_element_length_m,
            "internal_damping_s": self.internal_damping_s,
            "assumptions": dict(self.assumptions),
        }


def load_rig(path: str | Path | None = None) -> Rig:
    """Read and validate a rig file (the default rig when ``path`` is None).

    Parameters
    ----------
    path
        A rig TOML file, units in its key names (``clearance_m``,
        ``support_stiffness_n_m``); None: the embedded Bath rig
        (``model/rigs/bath.toml``).

    Returns
    -------
    Rig
        The resolved rig in SI units (m, kg, N, A, s, rad/s), with its file's
        hash (``Rig.hash``), which trajectories and tables record.

    Raises
    ------
    ConfigError
        For any unknown, missing or inconsistent key; the message names the
        file and the key.
    """
    p = Path(path) if path is not None else DEFAULT_RIG
    raw = read_toml(p)
    sha = hashlib.sha256(p.read_bytes()).hexdigest()
    root = Table(raw, p)

    info = root.table("rig")
    name = info.string("name")
    description = info.string("description", "")
    info.finish()

    mt = root.table("material")
    material = Material(
        mt.positive("youngs_modulus_pa"),
        mt.in_range("poisson_ratio", 0.0, 0.5),
        mt.positive("density_kg_m3"),
    )
    mt.finish()
    rho = material.density_kg_m3

    sh = root.table("shaft")
    sections = []
    for s in sh.tables("section"):
        sec = ShaftSection(
            s.nonnegative("start_m"),
            s.positive("end_m"),
            s.positive("outer_diameter_m"),
            s.nonnegative("inner_diameter_m"),
        )
        if sec.end_m <= sec.start_m:
            raise s.error("end_m", f"must exceed start_m ({sec.start_m} m)")
        if sec.inner_diameter_m >= sec.outer_diameter_m:
            raise s.error("inner_diameter_m", "must be smaller than outer_diameter_m")
        expected_start = sections[-1].end_m if sections else 0.0
        if not math.isclose(sec.start_m, expected_start, abs_tol=1e-9):
            raise s.error("start_m", f"sections must be contiguous from 0; expected {expected_start} m")
        sections.append(sec)
        s.finish()
    if not sections:
        raise sh.error("section", "at least one shaft section is needed")
    stated_mass = sh.positive("assembly_mass_kg")
    mass_tol = sh.positive("assembly_mass_tolerance_kg")
    max_el = sh.positive("max_element_length_m")
    beta = sh.nonnegative("internal_damping_s")
    sh.finish()
    length = sections[-1].end_m

    def on_shaft(t: Table, key: str, z: float, half_width: float = 0.0) -> None:
        if z - half_width < -1e-12 or z + half_width > length + 1e-12:
            raise t.error(key, f"station at {z} m (half-width {half_width} m) lies outside the shaft [0, {length}] m")

    named: dict[str, str] = {}  # body name -> the key that gave it

    def bodies(key: str, kind: str, mass_key: str | None) -> tuple[Body, ...]:
        out = []
        for t in root.tables(key, optional=True):
            b = annulus_body(t, kind, rho, mass_key, length, stated_mass)
            # unbalance, disturbances and results name bodies: one name, one body
            if b.name in named:
                raise t.error("name", f"{b.name!r} already names {named[b.name]}")
            named[b.name] = t.prefix
            on_shaft(t, "position_m", b.position_m, b.length_m / 2)
            t.finish()
            out.append(b)
        return tuple(out)

    disks = bodies("disk", "disk", "mass_kg")
    if not disks:
        raise root.error("disk", "at least one disk is needed (unbalance acts at disks)")
    laminations = bodies("lamination", "lamination", None)
    sleeves = bodies("sleeve", "sleeve", None)

    ub = root.table("unbalance")
    unbalance_radius = ub.positive("radius_m")
    ub.finish()

    dr = root.table("drive")
    max_speed = dr.positive("max_speed_rad_s")
    dr.finish()

    at = root.table("amb")
    amb_stations = stations(at, "station")
    for i, s in enumerate(amb_stations):
        on_shaft(at, f"station[{i}].position_m", s.position_m)
    axes = at.numbers("axis_angles_from_vertical_deg", length=2)
    amb = AmbParams(
        at.positive("force_coefficient_n_m2_a2"),
        at.positive("clearance_m"),
        at.positive("capacity_per_axis_n"),
        at.positive("bias_current_a"),
        at.positive("actuator_bandwidth_hz"),
        (axes[0], axes[1]),
        at.positive("equivalent_stiffness_n_m"),
        at.positive("equivalent_damping_n_s_m"),
        amb_stations,
    )
    if not math.isclose(abs(axes[0] - axes[1]), 90.0, abs_tol=1e-6):
        raise at.error("axis_angles_from_vertical_deg", "the two control axes must be orthogonal")
    # The bias current is assumed: the capacity is reached at i = i0 with one
    # coil at 2 i0 (centred rotor), F = 4 km i0^2 / c^2.
    cap = 4.0 * amb.force_coefficient_n_m2_a2 * amb.bias_current_a**2 / amb.clearance_m**2
    if not math.isclose(cap, amb.capacity_per_axis_n, rel_tol=0.01):
        raise at.error(
            "bias_current_a",
            f"gives a capacity 4 km i0^2/c^2 = {cap:.1f} N, not the stated "
            f"capacity_per_axis_n = {amb.capacity_per_axis_n} N (1 % tolerance)",
        )
    at.finish()

    ct = root.table("controller")
    controller = ControllerGains(
        ct.positive("proportional_a_m"),
        ct.nonnegative("integral_a_m_s"),
        ct.positive("derivative_a_s_m"),
        ct.positive("derivative_filter_hz"),
        ct.positive("lead_zero_hz"),
        ct.positive("lead_pole_hz"),
        ct.positive("sensor_filter_hz"),
        ct.positive("design_frequency_rad_s"),
    )
    ct.finish()

    tt = root.table("tdb")
    tdb_stations = stations(tt, "station")
    for i, s in enumerate(tdb_stations):
        on_shaft(tt, f"station[{i}].position_m", s.position_m)
    tdb = TdbParams(
        tt.positive("clearance_m"),
        tt.positive("width_m"),
        tt.positive("radius_m"),
        tt.positive("support_stiffness_n_m"),
        tt.positive("support_damping_n_s_m"),
        tt.positive("moving_mass_kg"),
        tt.nonnegative("friction_coefficient"),
        tt.positive("actuator_bandwidth_hz"),
        tt.positive("piezo_bandwidth_hz"),
        tt.positive("stroke_radial_m"),
        tt.positive("blocking_force_n"),
        tdb_stations,
    )
    if tdb.clearance_m >= amb.clearance_m:
        raise tt.error(
            "clearance_m",
            f"TDB clearance {tdb.clearance_m} m must be smaller than the AMB clearance "
            f"{amb.clearance_m} m, or the TDB does not protect the AMB",
        )
    if tdb.stroke_radial_m >= tdb.clearance_m:
        raise tt.error("stroke_radial_m", "the piston stroke must be smaller than the TDB clearance")
    tt.finish()

    asm = root.table("assumptions", optional=True)
    assumptions = {}
    for k in list(asm.data):
        reason = asm.string(k)
        if not _dotted_key_exists(raw, k):
            raise asm.error(k, "names no key of this file")
        assumptions[k] = reason
    asm.finish()
    root.finish()

    rig = Rig(
        name=name,
        description=description,
        path=str(p),
        sha256=sha,
        material=material,
        sections=tuple(sections),
        disks=disks,
        laminations=laminations,
        sleeves=sleeves,
        amb=amb,
        controller=controller,
        tdb=tdb,
        max_element_length_m=max_el,
        internal_damping_s=beta,
        stated_assembly_mass_kg=stated_mass,
        assembly_mass_tolerance_kg=mass_tol,
        unbalance_radius_m=unbalance_radius,
        max_speed_rad_s=max_speed,
        assumptions=assumptions,
    )
    total = rig.assembly_mass_kg()
    if abs(total - stated_mass) > mass_tol:
        raise ConfigError(
            p,
            "shaft.assembly_mass_kg",
            f"the shaft and bodies add up to {total:.3f} kg, not the stated {stated_mass} kg (tolerance {mass_tol} kg)",
        )
    return rig


def _dotted_key_exists(raw: dict[str, Any], dotted: str) -> bool:
    node: Any = raw
    for part in dotted.split("."):
        name, _, index = part.partition("[")
        if not isinstance(node, dict) or name not in node:
            return False
        node = node[name]
        if index:
            try:
                node = node[int(index.rstrip("]"))]
            except (ValueError, IndexError, TypeError):
                return False
    return True
