"""The parts of a rig (material, shaft sections, bodies, stations, AMBs, controller gains, TDBs),
and the two readers that build bodies and stations from the rig file's tables.

Examples
--------
>>> from relev.model.rig import load_rig
>>> rig = load_rig()
>>> isinstance(rig.amb, AmbParams), [s.name for s in rig.amb.stations]
(True, ['A', 'B'])
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from relev.model.config import Table
from relev.model.lumped import annulus_inertia


@dataclass(frozen=True)
class Material:
    youngs_modulus_pa: float
    poisson_ratio: float
    density_kg_m3: float

    @property
    def shear_modulus_pa(self) -> float:
        return self.youngs_modulus_pa / (2.0 * (1.0 + self.poisson_ratio))


@dataclass(frozen=True)
class ShaftSection:
    start_m: float
    end_m: float
    outer_diameter_m: float
    inner_diameter_m: float


@dataclass(frozen=True)
class Body:
    """A rigid body on the shaft (disk, lamination stack or sleeve)."""

    name: str
    kind: str
    position_m: float
    mass_kg: float
    polar_kg_m2: float
    diametral_kg_m2: float
    length_m: float
    outer_radius_m: float
    inner_radius_m: float


@dataclass(frozen=True)
class Station:
    name: str
    position_m: float


@dataclass(frozen=True)
class AmbParams:
    """Magnetic bearing data common to all AMB stations."""

    force_coefficient_n_m2_a2: float
    clearance_m: float
    capacity_per_axis_n: float
    bias_current_a: float
    actuator_bandwidth_hz: float
    axis_angles_from_vertical_deg: tuple[float, float]
    equivalent_stiffness_n_m: float
    equivalent_damping_n_s_m: float
    stations: tuple[Station, ...]


@dataclass(frozen=True)
class ControllerGains:
    """Decentralised PID with filtered derivative, lead stage and sensor low-pass.

    ``current = -(kp + ki/s + kd s/(1 + s/wd)) (1 + s/wz)/(1 + s/wp) Fs(s) y``
    per axis, with ``Fs`` a second-order Butterworth low-pass. The gains are designed by
    :mod:`relev.analysis.amb_design` and stored in the rig file as data.
    """

    proportional_a_m: float
    integral_a_m_s: float
    derivative_a_s_m: float
    derivative_filter_hz: float
    lead_zero_hz: float
    lead_pole_hz: float
    sensor_filter_hz: float
    design_frequency_rad_s: float


@dataclass(frozen=True)
class TdbParams:
    clearance_m: float
    width_m: float
    radius_m: float
    support_stiffness_n_m: float
    support_damping_n_s_m: float
    moving_mass_kg: float
    friction_coefficient: float
    actuator_bandwidth_hz: float
    piezo_bandwidth_hz: float
    stroke_radial_m: float
    blocking_force_n: float
    stations: tuple[Station, ...]


def annulus_body(t: Table, kind: str, rho: float, mass_key: str | None, shaft_m: float, assembly_kg: float) -> Body:
    """A body given by its annulus; with ``mass_key`` the mass is given and the length derived.

    A body longer than the shaft (``shaft_m``) or heavier than the whole
    assembly (``assembly_kg``) is refused under the key the file gives
    (its mass or length), not under a quantity derived from it."""
    name = t.string("name")
    pos = t.number("position_m")
    ro = t.positive("outer_radius_m")
    ri = t.nonnegative("inner_radius_m")
    if ri >= ro:
        raise t.error("inner_radius_m", f"must be smaller than outer_radius_m ({ro} m)")
    key = mass_key or "length_m"
    if mass_key is not None:
        mass = t.positive(mass_key)
        if mass > assembly_kg:
            raise t.error(mass_key, f"{mass:g} kg is more than the whole assembly (shaft.assembly_mass_kg = {assembly_kg:g} kg)")
        length = mass / (rho * math.pi * (ro**2 - ri**2))
    else:
        length = t.positive("length_m")
        rho = t.positive("density_kg_m3", rho)
    if length > shaft_m:
        how = f"with its radii and density gives a {length:.3g} m long {kind}" if mass_key else f"{length:g} m"
        raise t.error(key, f"{how}, longer than the shaft ({shaft_m:g} m)")
    m, ip, idd = annulus_inertia(ro, ri, length, rho)
    if m > assembly_kg:
        raise t.error(key, f"gives {m:.3g} kg, more than the whole assembly (shaft.assembly_mass_kg = {assembly_kg:g} kg)")
    return Body(name, kind, pos, m, ip, idd, length, ro, ri)


def stations(t: Table, name: str) -> tuple[Station, ...]:
    out: list[Station] = []
    for s in t.tables(name):
        st = Station(s.string("name"), s.number("position_m"))
        # channels, schedules and results are keyed by the station name
        twin = next((j for j, o in enumerate(out) if o.name == st.name), None)
        if twin is not None:
            raise s.error("name", f"{st.name!r} already names {t.key(name)}[{twin}]")
        out.append(st)
        s.finish()
    if not out:
        raise t.error(name, "at least one station is needed")
    return tuple(out)
