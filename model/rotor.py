"""Finite-element rotor: mesh, assembled matrices and station maps.

The rotor equation is
``M q'' + (C + Omega G) q' + (K - Omega C J) q = f`` with four coordinates per
node ``[u, v, theta, psi]`` (see :mod:`relev.model.beam`). ``K`` is the free-free
shaft stiffness. ``C = beta K`` is Kelvin-Voigt material damping, which acts
in the rotating frame; seen from the stationary frame it brings the
circulatory term ``-Omega C J q`` (``J`` turns each node's deflection by 90
degrees about the spin axis), destabilising for forward whirl below the spin
speed. Bearings are added by the analyses and the simulator, which know
whether the AMB is linearised or nonlinear.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> rotor = build_rotor(load_rig())
>>> rotor.n_dof == 4 * len(rotor.nodes_m)
True
>>> round(float(rotor.translational_mass_kg()), 2)
10.0
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from relev.model.beam import BeamSection, element_matrices
from relev.model.lumped import rigid_body_matrices
from relev.model.rig import Rig

DOF_PER_NODE = 4
U, V, THETA, PSI = range(4)


class Rotor(Protocol):
    """What analyses need of a rotor model, full or reduced.

    ``expansion`` maps the model's coordinates to the full FE coordinates
    (identity for the full model); ``nodes_m`` are the FE node positions.
    """

    M: np.ndarray
    K: np.ndarray
    G: np.ndarray
    C: np.ndarray
    nodes_m: np.ndarray

    @property
    def n_dof(self) -> int: ...

    @property
    def expansion(self) -> np.ndarray: ...

    def circulatory(self) -> np.ndarray: ...

    def translation_map(self, station: str) -> np.ndarray: ...


GRAVITY_M_S2 = 9.80665


def gravity_load(rotor: Rotor) -> np.ndarray:
    """Generalised weight force (N) on the rotor's coordinates, gravity along -y.

    ``f = -g M r_y`` with ``r_y`` the unit vertical translation of the full FE
    model (exact for the consistent mass matrix), projected through
    ``expansion`` for a reduced rotor.
    """
    full_mass = getattr(rotor, "full", rotor).M
    r_y_full = np.zeros(full_mass.shape[0])
    r_y_full[1::DOF_PER_NODE] = 1.0
    return -GRAVITY_M_S2 * rotor.expansion.T @ (full_mass @ r_y_full)


@dataclass(frozen=True)
class RotorModel:
    """Assembled free-free rotor.

    Attributes
    ----------
    nodes_m : ndarray
        Axial node positions.
    M, K, G : ndarray
        Mass, stiffness and gyroscopic (per rad/s of spin) matrices.
    C : ndarray
        Internal (rotating-frame) damping ``beta K``.
    station_nodes : dict
        Node index of each named station (disks, ``amb_A``, ``tdb_A``, ...).
    element_lengths_m : ndarray
        Length of each shaft element.
    """

    nodes_m: np.ndarray
    M: np.ndarray
    K: np.ndarray
    G: np.ndarray
    C: np.ndarray
    station_nodes: dict[str, int]
    element_lengths_m: np.ndarray
    body_nodes: dict[str, int] = field(default_factory=dict)

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    @property
    def expansion(self) -> np.ndarray:
        return np.eye(self.n_dof)

    def dof(self, node: int, coord: int) -> int:
        return DOF_PER_NODE * node + coord

    def circulatory(self) -> np.ndarray:
        """Stiffness-like term per rad/s of spin from internal damping: ``-C J``."""
        return -self.C @ quarter_turn(self.n_dof)

    def translation_map(self, station: str) -> np.ndarray:
        """``(2, n_dof)`` matrix picking ``(u, v)`` at a station; its transpose
        distributes an ``(fx, fy)`` force there."""
        node = self.station_nodes[station]
        b = np.zeros((2, self.n_dof))
        b[0, self.dof(node, U)] = 1.0
        b[1, self.dof(node, V)] = 1.0
        return b

    def translational_mass_kg(self) -> float:
        """Total mass seen by a uniform x translation (mesh mass check)."""
        r = np.zeros(self.n_dof)
        r[U::DOF_PER_NODE] = 1.0
        return float(r @ self.M @ r)

    def rigid_modes(self) -> np.ndarray:
        """The two rigid-body modes of the x-z plane: translation and tilt."""
        z = self.nodes_m
        t = np.zeros(self.n_dof)
        t[U::DOF_PER_NODE] = 1.0
        r = np.zeros(self.n_dof)
        r[U::DOF_PER_NODE] = z
        r[PSI::DOF_PER_NODE] = 1.0
        return np.column_stack([t, r])


def quarter_turn(n_dof: int) -> np.ndarray:
    """``J``: rotates every node's (u, v) and (theta, psi) by +90 degrees about z.

    ``(psi, -theta)`` transforms like ``(u, v)``, so ``J`` maps
    ``u -> -v, v -> u, theta -> -psi, psi -> theta``.
    """
    j = np.zeros((n_dof, n_dof))
    for b in range(0, n_dof, DOF_PER_NODE):
        j[b + U, b + V] = -1.0
        j[b + V, b + U] = 1.0
        j[b + THETA, b + PSI] = -1.0
        j[b + PSI, b + THETA] = 1.0
    return j


def mesh_nodes(rig: Rig, max_element_length_m: float | None = None) -> np.ndarray:
    """Node positions: every station and section boundary, then uniform
    subdivision of each interval to at most ``max_element_length_m``."""
    h = max_element_length_m or rig.max_element_length_m
    keys = {0.0, rig.shaft_length_m}
    keys.update(s.start_m for s in rig.sections)
    keys.update(b.position_m for b in rig.bodies)
    keys.update(s.position_m for s in rig.amb.stations)
    keys.update(s.position_m for s in rig.tdb.stations)
    ordered = sorted(keys)
    merged = [ordered[0]]
    for z in ordered[1:]:
        if z - merged[-1] > 1e-9:
            merged.append(z)
    nodes = [merged[0]]
    for a, b in itertools.pairwise(merged):
        n = max(1, math.ceil((b - a) / h - 1e-9))
        nodes.extend(a + (b - a) * (k + 1) / n for k in range(n))
    return np.array(nodes)


def _node_at(nodes: np.ndarray, z: float) -> int:
    i = int(np.argmin(np.abs(nodes - z)))
    if abs(nodes[i] - z) > 1e-9:
        raise ValueError(f"no node at {z} m")
    return i


def build_rotor(rig: Rig, max_element_length_m: float | None = None) -> RotorModel:
    """Assemble the rotor of a rig.

    Parameters
    ----------
    rig
        The validated rig.
    max_element_length_m
        Mesh size (m); defaults to the rig's ``shaft.max_element_length_m``.

    Returns
    -------
    RotorModel
        The free-free FE rotor: node positions (m), mass (kg, kg m^2),
        stiffness (N/m, N m/rad), gyroscopic (per rad/s of spin) and internal
        damping matrices, and the node of each station.
    """
    nodes = mesh_nodes(rig, max_element_length_m)
    n = DOF_PER_NODE * len(nodes)
    M = np.zeros((n, n))
    K = np.zeros((n, n))
    G = np.zeros((n, n))
    mat = rig.material
    lengths = np.diff(nodes)
    for e, (za, zb) in enumerate(itertools.pairwise(nodes)):
        mid = 0.5 * (za + zb)
        sec = next(s for s in rig.sections if s.start_m - 1e-12 <= mid <= s.end_m + 1e-12)
        bs = BeamSection(
            sec.outer_diameter_m,
            sec.inner_diameter_m,
            mat.youngs_modulus_pa,
            mat.shear_modulus_pa,
            mat.density_kg_m3,
        )
        m, k, g = element_matrices(bs, zb - za)
        s = slice(DOF_PER_NODE * e, DOF_PER_NODE * e + 8)
        M[s, s] += m
        K[s, s] += k
        G[s, s] += g
    body_nodes = {}
    for b in rig.bodies:
        i = _node_at(nodes, b.position_m)
        body_nodes[b.name] = i
        mb, gb = rigid_body_matrices(b.mass_kg, b.polar_kg_m2, b.diametral_kg_m2)
        s = slice(DOF_PER_NODE * i, DOF_PER_NODE * i + 4)
        M[s, s] += mb
        G[s, s] += gb
    stations = {name: _node_at(nodes, z) for name, z in rig.station_positions().items()}
    C = rig.internal_damping_s * K
    return RotorModel(nodes, M, K, G, C, stations, lengths, body_nodes)
