"""Bounds of the recovery NLP: its stage rows at each node, its rows in order, and its variables.

:func:`relev.ocp.problem.build_nlp` writes the NLP's expressions and takes
their bounds from here. A stage's path block has its rows in the order of
:attr:`StageRows.groups` (the order ``build_nlp``'s stage writes them). The
bounds are in the NLP's scaled units: forces in kN
(:data:`relev.ocp.nlp.FORCE_SCALE_N`), displacements in 0.1 mm
(:data:`relev.ocp.nlp.DISP_SCALE_M`), the AMB load per unit of capacity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from relev.model.controller import actuator_rate_rad_s
from relev.ocp.case import Case
from relev.ocp.dynamics import N_W, OcpModel
from relev.ocp.nlp import DISP_SCALE_M, N_L, Layout

APPROACH_SCALE_M_S = 0.1
STROKE_FILL = 1.0 - 1e-3
ORBIT_OUTPUTS = np.r_[12:16, 0:4]
"""The outputs an orbit target constrains: the rotor at each TDB and the AMB axis displacements."""


@dataclass
class StageRows:
    """What each row of a stage's path block constrains, and its bounds at each node."""

    groups: list[str]
    lower: np.ndarray
    """``(N + 1, rows)``: the lower bound of each row at each node."""
    upper: np.ndarray
    keep: np.ndarray
    """Rows with a finite bound: a row with neither bound constrains nothing and is left out."""
    sub_nodes: np.ndarray
    """Nodes that carry the part of the clearance checks between the nodes known at their interval's start."""

    def rows(self, name: str) -> slice:
        """The rows of group ``name`` (empty where the stage has none)."""
        i = self.groups.index(name) if name in self.groups else 0
        return slice(i, i + self.groups.count(name))


def stage_rows(
    case: Case,
    om: OcpModel,
    x_init: np.ndarray,
    h_in: np.ndarray,
    fractions: np.ndarray,
    window: bool,
    peak: bool,
    approach: bool,
    simulate_only: bool,
) -> StageRows:
    """The stage rows' groups and bounds at each node; ``h_in`` (s) is the interval that ends at each
    node, ``fractions`` the instants of the clearance checks between the nodes."""
    rig = om.rig
    n_y = om.output_map.shape[0]
    k_n = len(h_in)
    n_fine = case.fine_intervals
    n_eq = n_y + N_W
    lb_p = np.r_[np.zeros(n_eq), np.zeros(N_L), -np.inf * np.ones(N_L)]
    ub_p = np.r_[np.zeros(n_eq), np.inf * np.ones(N_L), case.sigma_start * np.ones(N_L)]
    rev = case.intervals_per_revolution
    n_sub_rows = 2 * len(fractions)
    groups = ["outputs"] * n_y + ["nonlinear inputs"] * N_W + ["contact gap"] * N_L + ["complementarity"] * N_L
    if not simulate_only:
        groups += ["AMB capacity"] * 4 + ["AMB displacement"] * 4 + ["piston stroke"] * 2 + ["piston rate"] * 4
        groups += ["TDB clearance at the nodes"] * 2 + ["peak force"] * (N_L if peak else 0)
        groups += ["approach speed"] * (N_L if approach else 0)
    groups += ["TDB clearance between the nodes"] * n_sub_rows
    st = StageRows(groups, np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool), np.zeros(0, dtype=bool))
    if not simulate_only:
        lim = case.amb_displacement_limit_fraction
        # a hair inside the stroke: IPOPT meets inequalities only to its
        # tolerance, and the exported trajectory must not exceed the actuator
        stroke = (STROKE_FILL * case.max_demand_m / DISP_SCALE_M) ** 2
        lb_p = np.r_[lb_p, -np.ones(4), -lim * np.ones(4), -np.inf * np.ones(2), np.zeros(4), -np.inf * np.ones(2)]
        ub_p = np.r_[ub_p, np.ones(4), lim * np.ones(4), stroke * np.ones(2), np.zeros(4), np.inf * np.ones(2)]
        if peak:
            lb_p = np.r_[lb_p, -np.inf * np.ones(N_L)]
            ub_p = np.r_[ub_p, np.zeros(N_L)]
        if approach:
            lb_p = np.r_[lb_p, -np.inf * np.ones(N_L)]
            ub_p = np.r_[ub_p, case.max_approach_speed_m_s / APPROACH_SCALE_M_S * np.ones(N_L)]
    lb_p = np.r_[lb_p, -np.inf * np.ones(n_sub_rows)]
    ub_p = np.r_[ub_p, np.inf * np.ones(n_sub_rows)]
    lbp = np.tile(lb_p, (k_n, 1))
    ubp = np.tile(ub_p, (k_n, 1))
    if not simulate_only:
        # the demand rate the piston bandwidth allows over the interval that ends at the node
        rate_rows = st.rows("piston rate")
        rate = 2 * np.pi * case.demand_bandwidth_hz * case.max_demand_m * h_in / DISP_SCALE_M
        lbp[:, rate_rows] = -rate[:, None]
        ubp[:, rate_rows] = rate[:, None]
        margin = (rig.tdb.clearance_m - case.terminal_clearance_margin_m) / DISP_SCALE_M
        rad = st.rows("TDB clearance at the nodes")
        ubp[k_n - rev :, rad] = margin
        # the first node is the given rub state: its AMB may sit beyond the limits
        cap = st.rows("AMB capacity")
        for amb in (cap, st.rows("AMB displacement")):
            lbp[0, amb] = -np.inf
            ubp[0, amb] = np.inf
        if approach:
            ubp[0, st.rows("approach speed")] = np.inf
        # and the AMB load it starts with may exceed the capacity (22 g: 1.11 x).
        # The coil current follows its command only through the amplifier lag,
        # so no input can unload the AMB at once: for three lag time constants
        # the bound is the start's load where that is the larger
        start_load = np.abs(np.asarray(om.amb_force(om.output_map @ x_init))) / rig.amb.capacity_per_axis_n
        held = case.node_times_s < 3.0 / actuator_rate_rad_s(rig.amb)
        held[0] = False  # the given state keeps the unbounded rows set above
        lbp[held, cap] = -np.maximum(1.0, start_load)
        ubp[held, cap] = np.maximum(1.0, start_load)
        if window:
            free = (rig.tdb.clearance_m - case.free_clearance_margin_m) / DISP_SCALE_M
            ubp[n_fine:, rad] = np.minimum(ubp[n_fine:, rad], free)
            ubp[n_fine + 1 :, st.rows("TDB clearance between the nodes")] = free**2
    # a row with neither bound constrains nothing: each node keeps only the
    # others, and carries the clearance checks' part (sub) only where its
    # checks are bounded (after the contact window): the factorisation's
    # cost grows fast with a stage's size.
    keep = np.isfinite(lbp) | np.isfinite(ubp)
    sub_rows = st.rows("TDB clearance between the nodes")
    sub_nodes = keep[:, sub_rows].any(axis=1)
    # (without a contact window there are no such checks: all() of none is True)
    if n_sub_rows and not np.array_equal(keep[:, sub_rows].all(axis=1), sub_nodes):
        raise AssertionError("the clearance checks between the nodes are bounded in part at a node")
    st.lower, st.upper, st.keep, st.sub_nodes = lbp, ubp, keep, sub_nodes
    return st


def orbit_band(y_target: np.ndarray, tol: float, s_y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scaled bounds (output scales ``s_y``) of the :data:`ORBIT_OUTPUTS`: the orbit target plus or minus ``tol``."""
    pick = ORBIT_OUTPUTS
    return (y_target[pick] - tol) / s_y[pick], (y_target[pick] + tol) / s_y[pick]


@dataclass
class RowBounds:
    """The bounds of the NLP's rows in order (shooting defects, then each node's kept path rows, then
    the terminal rows), what each constrains and at which node, and where the complementarity rows are."""

    lower: list[np.ndarray]
    upper: list[np.ndarray]
    groups: list[str]
    nodes: list[int]
    complementarity: list[int]
    n_integral: int


def row_bounds(
    case: Case,
    lay: Layout,
    st: StageRows,
    kept_rows: list[tuple[int, ...]],
    y_orbit: np.ndarray,
    s_y: np.ndarray,
    integral_map: np.ndarray | None,
    x_orbit_last: np.ndarray,
    simulate_only: bool,
) -> RowBounds:
    """The rows' bounds; ``integral_map`` (None without integral-current rows) maps the state to the
    integral currents, whose targets are those of the final orbit state ``x_orbit_last``."""
    k_n = lay.n_nodes
    n = k_n - 1
    compl = st.rows("complementarity")
    lbg, ubg, comp_rows, groups, row_nodes = [], [], [], [], []
    row = 0
    for k in range(k_n):
        if k < n:
            ns = lay.ns(k + 1)
            lbg.append(np.zeros(ns))
            ubg.append(np.zeros(ns))
            groups += ["shooting defects"] * ns
            row_nodes += [k + 1] * ns  # the defect shows at the interval's end
            row += ns
        kept = list(kept_rows[k])
        lbg.append(st.lower[k, kept])
        ubg.append(st.upper[k, kept])
        groups += [st.groups[i] for i in kept]
        row_nodes += [k] * len(kept)
        comp_rows += [row + j for j, i in enumerate(kept) if compl.start <= i < compl.stop]
        row += len(kept)
    pick = ORBIT_OUTPUTS
    if not simulate_only:
        lo, hi = orbit_band(y_orbit, case.terminal_orbit_tolerance_m, s_y)
        lbg.append(lo)
        ubg.append(hi)
        groups += ["terminal orbit"] * len(pick)
        row_nodes += [n] * len(pick)
    n_int = integral_map.shape[0] if integral_map is not None else 0
    if integral_map is not None:
        i_orb = integral_map @ x_orbit_last
        tol_i = case.terminal_integral_current_tolerance_a
        lbg.append(i_orb - tol_i)
        ubg.append(i_orb + tol_i)
        groups += ["terminal integral current"] * n_int
        row_nodes += [n] * n_int
    return RowBounds(lbg, ubg, groups, row_nodes, comp_rows, n_int)


def variable_bounds(
    case: Case,
    lay: Layout,
    window: bool,
    simulate_only: bool,
    fixed_u: np.ndarray | None,
    y_held: np.ndarray,
    s_y: np.ndarray,
    peak: bool,
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Lower and upper bounds of the variables, and the indices of the held nodes' bounded outputs.

    The initial state is fixed through ``zeta_0 = xi_0 - G1 W_0``, which
    leaves ``W_0`` free: the first stage's ``Y`` constraint then pins
    ``xi_0 = V^-1 x_init``. ``y_held``: the orbit's outputs at the held nodes
    (``n_y x m``).
    """
    k_n = lay.n_nodes
    n_fine = case.fine_intervals
    rev = case.intervals_per_revolution
    lbx = -np.inf * np.ones(lay.n_vars)
    ubx = np.inf * np.ones(lay.n_vars)
    cur_max = 0.0 if (simulate_only or case.inputs == "tdb") else case.max_current_a
    dem_max = 0.0 if (simulate_only or case.inputs == "amb") else case.max_demand_m / DISP_SCALE_M
    for k in range(k_n):
        lbx[lay.control(k, "lam")] = 0.0
        if window and k >= n_fine:
            ubx[lay.control(k, "lam")] = 0.0
        iu = lay.control(k, "u")
        quiet = k == 0 or k >= k_n - rev
        cm, dmx = (0.0, 0.0) if quiet else (cur_max, dem_max)
        lbx[iu[:4]], ubx[iu[:4]] = -cm, cm
        lbx[iu[4:]], ubx[iu[4:]] = -dmx, dmx
        if simulate_only and fixed_u is not None:
            lbx[iu] = ubx[iu] = np.r_[fixed_u[:4, k], fixed_u[4:, k] / DISP_SCALE_M]
    hold_vars = []
    if not simulate_only:
        # the hold as bounds on the held nodes' outputs: no rows added (the
        # last node's terminal rows stay, looser or not)
        held_nodes = case.orbit_nodes if case.orbit_hold_revolutions else []
        for k, y_k in zip(held_nodes, y_held.T):
            iy = lay.control(k, "y")[ORBIT_OUTPUTS]
            lbx[iy], ubx[iy] = orbit_band(y_k, case.orbit_hold_tolerance_m, s_y)
            hold_vars.append(iy)
    lbx[lay.state(0, "up")] = ubx[lay.state(0, "up")] = 0.0
    lbx[lay.state(0, "sub")] = ubx[lay.state(0, "sub")] = 0.0
    if peak:
        lbx[lay.state(0, "peak")] = 0.0
    return lbx, ubx, hold_vars
