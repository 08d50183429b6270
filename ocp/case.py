"""Recovery cases as files (``ocp/cases/*.toml``).

A case fixes the unbalance and speed, how the high-fidelity simulator brings
the rotor into rub, and the OCP: horizon, intervals per revolution, inputs,
limits, weights and the homotopy. ``docs/solver.md`` lists every key and the
reasons for its default. Example::

    [case]
    name = "m22g"
    description = "..."
    speed_rad_s = 1170.0

    [unbalance]                # the shared shape of relev.model.excitation
    disks = ["disk1", "disk2", "disk3"]
    mass_kg = 22.0e-3
    phases_deg = [10.0, 0.0, -10.0]  # Disks 1 and 3 off phase: the rub side is not left to rounding

    [disturbance]              # what brings the rotor into rub
    station = "disk2"
    force_n = 600.0
    start_s = 0.2
    duration_s = 0.1
    direction_deg = 90.0

    [rub]
    settle_s = 0.7             # after the disturbance, before the OCP starts

    [ocp]
    horizon_revolutions = 6
    intervals_per_revolution = 12
    contact_revolutions = 1    # contact allowed, on a finer grid, only in the first revolutions
    contact_intervals_per_revolution = 96
    free_clearance_margin_m = 25e-6  # then the rotor keeps this far from the TDBs
    inputs = "both"            # "amb", "tdb" or "both"

Examples
--------
>>> c = load_case("m22g")
>>> c.inputs, c.horizon_revolutions > 0
('both', True)
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from relev.model.config import ConfigError, Table, read_toml
from relev.model.excitation import UnbalanceSpec, read_disturbance, read_unbalance
from relev.model.rig import Rig
from relev.model.simulation.inputs import Disturbance

CASE_DIR = Path(__file__).parent / "cases"
INPUT_SETS = ("amb", "tdb", "both")
OBJECTIVES = ("energy", "peak")


@dataclass(frozen=True)
class Case:
    """A recovery case as read by :func:`load_case` (SI units, as in the file)."""

    name: str
    description: str
    path: str
    speed_rad_s: float
    unbalance: UnbalanceSpec
    paper_label: str
    # bringing the rotor into rub
    disturbance: Disturbance
    settle_s: float
    # the OCP
    horizon_revolutions: int
    intervals_per_revolution: int
    inputs: str
    objective: str
    max_current_a: float
    max_demand_m: float
    demand_bandwidth_hz: float
    amb_displacement_limit_fraction: float
    terminal_clearance_margin_m: float
    terminal_orbit_tolerance_m: float
    weight_force: float
    weight_input: float
    weight_input_rate: float
    weight_terminal: float
    weight_proximity: float
    weight_force_rate: float
    proximity_margin_m: float
    reduction_cutoff_rad_s: float
    sigma_start: float
    sigma_end: float
    sigma_factor: float
    ipopt_tol: float
    max_iter_per_stage: int
    replay_extra_s: float
    guess_follow_revolutions: int
    guess_orbit_after_window: bool = True
    """The cold guess after the contact window is the contact-free orbit (:func:`relev.ocp.start.plan_from`)."""
    solver: str = "hybrid"
    """``hybrid`` (FATROP first stage, IPOPT after), ``ipopt`` or ``fatrop``; see :mod:`relev.ocp.solver`."""
    contact_revolutions: int = 0
    """With ``n > 0`` the first ``n`` revolutions form the *contact window*: the
    only place where the OCP may use contact, on ``contact_intervals_per_revolution``
    intervals per revolution. After it the contact force is zero and the rotor
    stays inside the clearance at the nodes and at ``inter_samples`` instants
    inside each interval. ``0``: one uniform grid, contact allowed throughout
    (checked at the nodes only)."""
    contact_intervals_per_revolution: int = 96
    inter_samples: int = 3
    free_clearance_margin_m: float = 25e-6
    """After the contact window the rotor stays this far inside the clearance,
    at the nodes and between them, so that a plan does not rely on grazing a
    TDB the plant may hit."""
    orbit_hold_revolutions: int = 0
    """With ``n > 0`` the rotor at the TDBs and AMBs is held within
    ``orbit_hold_tolerance_m`` of the contact-free orbit at every node of the
    final ``n`` revolutions, in a second homotopy from the solution without
    the hold (:func:`relev.ocp.solver.solve`). The terminal rows alone fix the last
    node's positions, not the motion through them, and the transient after
    the inputs end can then reach a TDB."""
    orbit_hold_tolerance_m: float = 10e-6
    max_approach_speed_m_s: float | None = None
    """With a value, the rotor may approach either TDB ring at no more than
    this radial speed where it touches it, and at most
    ``max_approach_speed_m_s + room / approach_braking_time_s`` where it has
    ``room`` (m) left, at every node after the first. An impact lasts 40-60
    us, less than a contact-window interval, and neither that grid nor a
    reduced rotor predicts its force, which grows with the approach speed
    (``relev reduction-replay``): the plan keeps its impacts slow. ``None``:
    no limit."""
    approach_braking_time_s: float = 0.2e-3
    terminal_integral_current_tolerance_a: float | None = None
    """With a value, the integral action of every AMB axis ends within this
    current (A) of its value on the contact-free orbit, at the last node and
    in the hold's homotopy. A rub winds the integrals up, and the integral is
    the loop's slowest state: left wound up, it drifts the rotor towards the
    TDB for many revolutions after the inputs end (from the 22 g orbit a
    0.1 A wind-up moves the rotor 40 um at TDB-B). ``None``: not constrained."""

    @property
    def rub_end_s(self) -> float:
        """Simulation time the rub state is taken: disturbance end plus settling."""
        return self.disturbance.start_s + self.disturbance.duration_s + self.settle_s

    @property
    def fine_intervals(self) -> int:
        """Intervals of the contact window (0 without one)."""
        return self.contact_revolutions * self.contact_intervals_per_revolution

    @property
    def orbit_nodes(self) -> np.ndarray:
        """Indices of the nodes with a contact-free orbit target: the last node
        (the terminal rows) and the nodes of the orbit hold, the last one last."""
        n_nodes = self.n_intervals + 1
        return np.arange(n_nodes - 1 - self.orbit_hold_revolutions * self.intervals_per_revolution, n_nodes)

    @property
    def revolution_s(self) -> float:
        import math

        return 2 * math.pi / self.speed_rad_s

    @property
    def step_s(self) -> float:
        """The interval outside the contact window (everywhere without one)."""
        return self.revolution_s / self.intervals_per_revolution

    @property
    def n_intervals(self) -> int:
        return self.fine_intervals + (self.horizon_revolutions - self.contact_revolutions) * self.intervals_per_revolution

    @property
    def steps_s(self) -> np.ndarray:
        """Length of each interval (s): the contact window's, then the others."""
        fine = self.revolution_s / max(self.contact_intervals_per_revolution, 1)
        return np.r_[np.full(self.fine_intervals, fine), np.full(self.n_intervals - self.fine_intervals, self.step_s)]

    @property
    def node_times_s(self) -> np.ndarray:
        """Times of the shooting nodes after the OCP start (s)."""
        return np.r_[0.0, np.cumsum(self.steps_s)]

    @property
    def horizon_s(self) -> float:
        return self.horizon_revolutions * self.revolution_s

    @property
    def ocp_start_s(self) -> float:
        """Simulation time of the OCP's first node: the rub state's."""
        return self.rub_end_s

    def with_inputs(self, inputs: str) -> Case:
        """The case with another input set, named ``<name>-<inputs>`` (its output folder)."""
        if inputs not in INPUT_SETS:
            raise ValueError(f"inputs must be one of {INPUT_SETS}")
        if inputs == self.inputs:
            return self
        return replace(self, inputs=inputs, name=f"{self.name}-{inputs}")


def case_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    return CASE_DIR / f"{name_or_path}.toml"


def available_cases() -> list[str]:
    return sorted(p.stem for p in CASE_DIR.glob("*.toml"))


def load_case(name_or_path: str | Path, rig: Rig | None = None) -> Case:
    """Read and check a case file.

    Parameters
    ----------
    name_or_path
        A case name (``m22g``: ``ocp/cases/m22g.toml``) or a TOML file.
    rig
        If given, station names and limits are checked against it.

    Returns
    -------
    Case

    Raises
    ------
    relev.model.config.ConfigError
        A missing file, an unknown or bad key, or inconsistent values; the
        message names the file and the key.
    """
    p = case_path(name_or_path)
    if not p.exists() and p.parent == CASE_DIR:
        raise ConfigError(p, "", f"no such case; available: {', '.join(available_cases())}")
    root = Table(read_toml(p), p)
    c = root.table("case")
    name = c.string("name")
    description = c.string("description", "")
    speed = c.positive("speed_rad_s")
    label = c.string("paper_label", "")
    c.finish()
    unbalance = read_unbalance(root.table("unbalance"), rig)
    disturbance = read_disturbance(root.table("disturbance"), rig)
    r = root.table("rub")
    settle = r.nonnegative("settle_s")
    r.finish()
    o = root.table("ocp")
    case = Case(
        name,
        description,
        str(p),
        speed,
        unbalance,
        label,
        disturbance,
        settle,
        horizon_revolutions=o.integer("horizon_revolutions", minimum=2),
        intervals_per_revolution=o.integer("intervals_per_revolution", minimum=4),
        inputs=o.string("inputs", "both", choices=INPUT_SETS),
        objective=o.string("objective", "energy", choices=OBJECTIVES),
        max_current_a=o.positive("max_current_a", 2.0),
        max_demand_m=o.positive("max_demand_m", 1.0e-4),
        demand_bandwidth_hz=o.positive("demand_bandwidth_hz", 800.0),
        amb_displacement_limit_fraction=o.in_range("amb_displacement_limit_fraction", 0.1, 0.99, 0.9),
        terminal_clearance_margin_m=o.nonnegative("terminal_clearance_margin_m", 30e-6),
        terminal_orbit_tolerance_m=o.positive("terminal_orbit_tolerance_m", 40e-6),
        weight_force=o.positive("weight_force", 1.0),
        weight_input=o.nonnegative("weight_input", 1e-3),
        weight_input_rate=o.nonnegative("weight_input_rate", 1e-3),
        weight_terminal=o.nonnegative("weight_terminal", 1.0),
        weight_proximity=o.nonnegative("weight_proximity", 10.0),
        weight_force_rate=o.nonnegative("weight_force_rate", 1.0),
        proximity_margin_m=o.nonnegative("proximity_margin_m", 50e-6),
        reduction_cutoff_rad_s=o.positive("reduction_cutoff_rad_s", 3000.0),
        sigma_start=o.positive("sigma_start", 1.0),
        sigma_end=o.positive("sigma_end", 1e-8),
        sigma_factor=o.in_range("sigma_factor", 1e-3, 0.9, 0.1),
        ipopt_tol=o.positive("ipopt_tol", 1e-6),
        max_iter_per_stage=o.integer("max_iter_per_stage", 300, minimum=1),
        replay_extra_s=o.positive("replay_extra_s", 0.5),
        guess_follow_revolutions=o.integer("guess_follow_revolutions", 3, minimum=0),
        guess_orbit_after_window=o.boolean("guess_orbit_after_window", Case.guess_orbit_after_window),
        solver=o.string("solver", Case.solver, choices=("hybrid", "ipopt", "fatrop")),
        contact_revolutions=o.integer("contact_revolutions", Case.contact_revolutions, minimum=0),
        contact_intervals_per_revolution=o.integer(
            "contact_intervals_per_revolution", Case.contact_intervals_per_revolution, minimum=4
        ),
        inter_samples=o.integer("inter_samples", Case.inter_samples, minimum=1),
        free_clearance_margin_m=o.nonnegative("free_clearance_margin_m", Case.free_clearance_margin_m),
        orbit_hold_revolutions=o.integer("orbit_hold_revolutions", Case.orbit_hold_revolutions, minimum=0),
        orbit_hold_tolerance_m=o.positive("orbit_hold_tolerance_m", Case.orbit_hold_tolerance_m),
        max_approach_speed_m_s=o.positive("max_approach_speed_m_s") if o.has("max_approach_speed_m_s") else None,
        approach_braking_time_s=o.positive("approach_braking_time_s", Case.approach_braking_time_s),
        terminal_integral_current_tolerance_a=(
            o.positive("terminal_integral_current_tolerance_a") if o.has("terminal_integral_current_tolerance_a") else None
        ),
    )
    o.finish()
    root.finish()
    if case.sigma_end > case.sigma_start:
        raise ConfigError(p, "ocp.sigma_end", "must not exceed sigma_start")
    if case.contact_revolutions > case.horizon_revolutions - 1:
        raise ConfigError(p, "ocp.contact_revolutions", "must leave the final revolution outside the contact window")
    if case.orbit_hold_revolutions > case.horizon_revolutions - max(case.contact_revolutions, 1):
        raise ConfigError(p, "ocp.orbit_hold_revolutions", "must leave the contact window and the first revolution out")
    if case.max_demand_m > 1.0:
        raise ConfigError(p, "ocp.max_demand_m", "is in metres; 1e-4 is the paper's 0.1 mm stroke")
    if rig is not None:
        if case.max_current_a > rig.amb.bias_current_a:
            raise ConfigError(p, "ocp.max_current_a", f"exceeds the bias current {rig.amb.bias_current_a:g} A")
        if case.max_demand_m > rig.tdb.stroke_radial_m:
            raise ConfigError(p, "ocp.max_demand_m", f"exceeds the TDB stroke {rig.tdb.stroke_radial_m:g} m")
    return case
