"""What a chunk of simulation hands the compiled step: the factored linear part, the kernel's
parameters, and the exogenous and input tables on the chunk's step grid.

Examples
--------
>>> import numpy as np
>>> idx, val = sparse_rows(np.array([[0.0, 2.0, 0.0], [1.0, 0.0, 3.0]]))
>>> idx.tolist(), val.tolist()
([[1, -1], [0, 2]], [[2.0, 0.0], [1.0, 3.0]])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from relev.model.contact import HertzLaw
from relev.model.simulation import kernel_layout as KL
from relev.model.simulation.assembly import SimModel
from relev.model.simulation.banded import block_factor
from relev.model.simulation.inputs import SimSetup
from relev.model.simulation.options import SimOptions


@dataclass
class Factor:
    speed: float
    bw: int
    blocks: tuple[np.ndarray, np.ndarray, np.ndarray]
    sinv: np.ndarray
    zt: np.ndarray
    dia: np.ndarray


def to_dia(a: np.ndarray, bw: int) -> np.ndarray:
    """Diagonal storage ``d[k, i] = a[i, i + k - bw]`` of a banded matrix."""
    n = a.shape[0]
    d = np.zeros((2 * bw + 1, n))
    for k in range(2 * bw + 1):
        off = k - bw
        i = np.arange(max(0, -off), min(n, n - off))
        d[k, i] = a[i, i + off]
    return d


def sparse_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``a`` as padded (index, value) arrays; index -1 pads."""
    nnz = [np.nonzero(r)[0] for r in a]
    width = max([len(x) for x in nnz] + [1])
    idx = -np.ones((a.shape[0], width), dtype=np.int64)
    val = np.zeros((a.shape[0], width))
    for r, cols in enumerate(nnz):
        idx[r, : len(cols)] = cols
        val[r, : len(cols)] = a[r, cols]
    return idx, val


def linear_factor(sm: SimModel, speed: float, h: float) -> Factor:
    s = sm.newmark_matrix(speed, h)
    bw = sm.bandwidth(speed, h)
    zt = np.ascontiguousarray(np.linalg.solve(s, sm.bnl).T)
    matrices = (sm.mass, sm.damping(speed), speed * sm.circulatory, sm.damping0, sm.stiffness)
    dia = np.stack([to_dia(a, bw) for a in matrices])
    if bw <= 7 and s.shape[0] % 4 == 0:
        blocks = block_factor(s)
        sinv = np.zeros((1, 1))
    else:
        blocks = (np.zeros((0, 4, 4)),) * 3
        sinv = np.ascontiguousarray(np.linalg.inv(s))
    return Factor(speed, bw, blocks, sinv, zt, dia)


AUDITS = {"off": KL.AUDIT_OFF, "full": KL.AUDIT_FULL, "sampled": KL.AUDIT_SAMPLED}


def kernel_parameters(sm: SimModel, law: HertzLaw, opt: SimOptions) -> np.ndarray:
    """The kernel's parameters (:mod:`relev.model.simulation.kernel_layout`); the caller sets each
    stretch's speed (``P_OMEGA``) and kind (``P_STRETCH``)."""
    rig = sm.rig
    p = np.zeros(KL.N_PAR)
    p[KL.P_KM] = rig.amb.force_coefficient_n_m2_a2
    p[KL.P_CM] = rig.amb.clearance_m
    p[KL.P_I0] = rig.amb.bias_current_a
    p[KL.P_CT] = rig.tdb.clearance_m
    p[KL.P_MU] = rig.tdb.friction_coefficient
    p[KL.P_RJ] = rig.tdb.radius_m - rig.tdb.clearance_m
    p[KL.P_VREG] = opt.friction_regularisation_m_s
    p[KL.P_HA] = law.a
    p[KL.P_HB] = law.b
    p[KL.P_KTE] = rig.tdb.support_stiffness_n_m
    p[KL.P_CTE] = rig.tdb.support_damping_n_s_m
    p[KL.P_STROKE] = rig.tdb.stroke_radial_m
    p[KL.P_FBLOCK] = rig.tdb.blocking_force_n
    p[KL.P_WP] = 2 * np.pi * rig.tdb.actuator_bandwidth_hz
    p[KL.P_AMB_LIMIT] = opt.amb_gap_fraction * rig.amb.clearance_m
    p[KL.P_ENERGY] = AUDITS[opt.energy_audit]
    p[KL.P_GUARD] = opt.guard_m
    return p


def exo_tables(setup: SimSetup, t: np.ndarray, theta: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Unbalance and disturbance forces (N) on the step grid, one column each
    (the columns of :func:`exo_distribution`)."""
    ub = setup.unbalance
    acc = setup.speed.acceleration(t)
    # at a constant speed the tangential terms add zeros: leaving them out changes no value
    steady = not acc.any()
    w2 = speed**2
    out = np.empty((len(t), 2 * (len(ub.disks) + len(setup.disturbances))))
    me = np.array(ub.masses_kg) * ub.radius_m
    for k in range(len(ub.disks)):
        ang = theta + ub.phases_rad[k]
        cos, sin = np.cos(ang), np.sin(ang)
        if steady:
            out[:, 2 * k] = me[k] * (w2 * cos)
            out[:, 2 * k + 1] = me[k] * (w2 * sin)
        else:
            out[:, 2 * k] = me[k] * (w2 * cos + acc * sin)
            out[:, 2 * k + 1] = me[k] * (w2 * sin - acc * cos)
    for j, d in enumerate(setup.disturbances):
        c = 2 * (len(ub.disks) + j)
        out[:, c], out[:, c + 1] = d.force_xy(t, theta)
    return out


def exo_distribution(sm: SimModel, setup: SimSetup) -> np.ndarray:
    """How each column of :func:`exo_tables` acts on the model's coordinates, ``(n, columns)``."""
    bx, by = setup.unbalance.distribution(sm.rotor)
    dist_cols = []
    for k in range(bx.shape[1]):
        dist_cols += [bx[:, k], by[:, k]]
    for d in setup.disturbances:
        b = sm.rotor.translation_map(d.station)
        dist_cols += [b[0], b[1]]
    dist = np.zeros((sm.n, len(dist_cols)))
    if dist_cols:
        dist[: sm.n_rotor] = np.column_stack(dist_cols)
    return dist


def input_tables(sm: SimModel, setup: SimSetup, t: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, ...]:
    u_add = np.zeros((len(t), sm.n_axes))
    p_axis = np.zeros((len(t), 2 * sm.n_tdb))
    for src in setup.inputs:
        u = src.amb_current_a(t, theta)
        if u is not None:
            u_add += u
        p = src.tdb_demand_m(t, theta)
        if p is not None:
            p_axis += p
    # per-axis piston demands to (x, y): p = sum_k p_k e_k
    p_ext = np.zeros_like(p_axis)
    e = sm.axis_tdb
    if p_axis.any():
        for j in range(sm.n_tdb):
            for k in range(2):
                p_ext[:, 2 * j : 2 * j + 2] += p_axis[:, 2 * j + k, None] * e[k][None, :]
    follow = np.zeros((len(t), sm.n_tdb))
    names = sm.tdb_names
    for f in setup.follow:
        follow[:, names.index(f.tdb)] += f.gain_at(t)
    return u_add, p_ext, follow


def exo_groups(setup: SimSetup) -> np.ndarray:
    return np.array([0] * (2 * len(setup.unbalance.disks)) + [1] * (2 * len(setup.disturbances)), dtype=np.int64)
