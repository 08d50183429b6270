"""Rigid lumped bodies on the shaft: disks, lamination stacks, sleeves.

A rigid body at a node adds ``diag(m, m, Id, Id)`` to the mass matrix and
``Ip`` to the gyroscopic matrix in the (theta, psi) block, following the
angular-momentum balance ``Id theta'' + Omega Ip psi' = M_theta`` and
``Id psi'' - Omega Ip theta' = M_psi`` (Friswell et al. 2010, eq. 3.x).

Examples
--------
>>> from relev.model.lumped import annulus_inertia
>>> m, ip, id_ = annulus_inertia(0.04, 0.015, 0.0316, 7900.0)
>>> round(m, 3)
1.078
"""

from __future__ import annotations

import numpy as np


def annulus_inertia(
    outer_radius_m: float, inner_radius_m: float, length_m: float, density_kg_m3: float
) -> tuple[float, float, float]:
    """Mass, polar and diametral inertia of a uniform annular cylinder.

    The diametral inertia is about an axis through the centre of mass,
    perpendicular to the spin axis.
    """
    ro2, ri2 = outer_radius_m**2, inner_radius_m**2
    mass = density_kg_m3 * np.pi * (ro2 - ri2) * length_m
    polar = 0.5 * mass * (ro2 + ri2)
    diametral = 0.25 * mass * (ro2 + ri2) + mass * length_m**2 / 12.0
    return float(mass), float(polar), float(diametral)


def rigid_body_matrices(mass_kg: float, polar_kg_m2: float, diametral_kg_m2: float) -> tuple[np.ndarray, np.ndarray]:
    """Nodal mass and gyroscopic (per unit speed) matrices of a rigid body."""
    m = np.diag([mass_kg, mass_kg, diametral_kg_m2, diametral_kg_m2])
    g = np.zeros((4, 4))
    g[2, 3] = polar_kg_m2
    g[3, 2] = -polar_kg_m2
    return m, g
