"""Timoshenko shaft element with four degrees of freedom per node.

Node coordinates are ``[u, v, theta, psi]``: translations along x and y and
rotations about x and y (Friswell et al., *Dynamics of Rotating Machines*,
2010, Section 5.4). With this convention ``psi = du/dz`` and
``theta = -dv/dz``, so the element matrices are built from the standard
single-plane Timoshenko matrices in ``(w, dw/dz)`` and mapped onto the two
bending planes with a sign flip for the y-z plane.

Examples
--------
>>> import numpy as np
>>> from relev.model.beam import BeamSection, element_matrices
>>> sec = BeamSection(outer_diameter_m=0.05, inner_diameter_m=0.0,
...                   youngs_modulus_pa=211e9, shear_modulus_pa=81.2e9,
...                   density_kg_m3=7810.0)
>>> m, k, g = element_matrices(sec, length_m=0.25)
>>> m.shape, bool(np.allclose(k, k.T)), bool(np.allclose(g, -g.T))
((8, 8), True, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BeamSection:
    """Uniform annular cross-section and its material.

    Attributes
    ----------
    outer_diameter_m, inner_diameter_m
        Section diameters. A solid shaft has ``inner_diameter_m = 0``.
    youngs_modulus_pa, shear_modulus_pa, density_kg_m3
        Isotropic material constants.
    """

    outer_diameter_m: float
    inner_diameter_m: float
    youngs_modulus_pa: float
    shear_modulus_pa: float
    density_kg_m3: float

    @property
    def area_m2(self) -> float:
        return np.pi / 4.0 * (self.outer_diameter_m**2 - self.inner_diameter_m**2)

    @property
    def second_moment_m4(self) -> float:
        return np.pi / 64.0 * (self.outer_diameter_m**4 - self.inner_diameter_m**4)

    @property
    def poisson_ratio(self) -> float:
        return self.youngs_modulus_pa / (2.0 * self.shear_modulus_pa) - 1.0

    @property
    def shear_coefficient(self) -> float:
        """Hutchinson/Cowper shear coefficient of a hollow circular section.

        This is the form Friswell et al. use (their eq. 5.88); it reduces to
        ``6(1+nu)/(7+6nu)`` for a solid section.
        """
        nu = self.poisson_ratio
        a = self.inner_diameter_m / self.outer_diameter_m
        a2 = (1.0 + a**2) ** 2
        return 6.0 * (1.0 + nu) * a2 / ((7.0 + 6.0 * nu) * a2 + (20.0 + 12.0 * nu) * a**2)


def _plane_matrices(sec: BeamSection, length_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Single-plane Timoshenko matrices in ``(w1, w1', w2, w2')``.

    Returns translational mass, stiffness and the rotational shape integral
    ``S = int N_phi^T N_phi dz`` (so that rotary inertia is ``rho I S`` and the
    gyroscopic coupling is ``rho Ip S``).
    """
    L = length_m
    E, G, rho = sec.youngs_modulus_pa, sec.shear_modulus_pa, sec.density_kg_m3
    A, I = sec.area_m2, sec.second_moment_m4
    phi = 12.0 * E * I / (sec.shear_coefficient * G * A * L**2)
    d = 1.0 + phi

    k = (E * I / (d * L**3)) * np.array(
        [
            [12.0, 6.0 * L, -12.0, 6.0 * L],
            [6.0 * L, (4.0 + phi) * L**2, -6.0 * L, (2.0 - phi) * L**2],
            [-12.0, -6.0 * L, 12.0, -6.0 * L],
            [6.0 * L, (2.0 - phi) * L**2, -6.0 * L, (4.0 + phi) * L**2],
        ]
    )

    m1 = 312.0 + 588.0 * phi + 280.0 * phi**2
    m2 = (44.0 + 77.0 * phi + 35.0 * phi**2) * L
    m3 = 108.0 + 252.0 * phi + 140.0 * phi**2
    m4 = (26.0 + 63.0 * phi + 35.0 * phi**2) * L
    m5 = (8.0 + 14.0 * phi + 7.0 * phi**2) * L**2
    m6 = (6.0 + 14.0 * phi + 7.0 * phi**2) * L**2
    mt = (rho * A * L / (840.0 * d**2)) * np.array(
        [
            [m1, m2, m3, -m4],
            [m2, m5, m4, -m6],
            [m3, m4, m1, -m2],
            [-m4, -m6, -m2, m5],
        ]
    )

    r8 = (3.0 - 15.0 * phi) * L
    r9 = (4.0 + 5.0 * phi + 10.0 * phi**2) * L**2
    r10 = (1.0 + 5.0 * phi - 5.0 * phi**2) * L**2
    s = (1.0 / (30.0 * L * d**2)) * np.array(
        [
            [36.0, r8, -36.0, r8],
            [r8, r9, -r8, -r10],
            [-36.0, -r8, 36.0, -r8],
            [r8, -r10, -r8, r9],
        ]
    )
    return mt, k, s


# Rows select (w1, w1', w2, w2') of each bending plane from the element's
# eight coordinates [u1 v1 th1 ps1 u2 v2 th2 ps2]. In the y-z plane the slope
# dv/dz is -theta, hence the negative entries.
_P_XZ = np.zeros((4, 8))
_P_XZ[[0, 1, 2, 3], [0, 3, 4, 7]] = 1.0
_P_YZ = np.zeros((4, 8))
_P_YZ[[0, 1, 2, 3], [1, 2, 5, 6]] = [1.0, -1.0, 1.0, -1.0]


def element_matrices(sec: BeamSection, length_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, stiffness and gyroscopic matrices of one shaft element.

    Parameters
    ----------
    sec
        Cross-section and material.
    length_m
        Element length.

    Returns
    -------
    m, k, g : ndarray, shape (8, 8)
        ``m`` includes translational and rotary inertia; ``g`` is the
        gyroscopic matrix per unit spin speed, entering as ``Omega * g @ qdot``.
    """
    mt, k, s = _plane_matrices(sec, length_m)
    rho_i = sec.density_kg_m3 * sec.second_moment_m4
    m_plane = mt + rho_i * s
    m = _P_XZ.T @ m_plane @ _P_XZ + _P_YZ.T @ m_plane @ _P_YZ
    kk = _P_XZ.T @ k @ _P_XZ + _P_YZ.T @ k @ _P_YZ
    # Generalised gyroscopic moment: theta = -N_phi P_yz q, psi = N_phi P_xz q,
    # and the disk relation (M_theta = Ip Omega psi', M_psi = -Ip Omega theta')
    # integrated along the element.
    coupling = _P_YZ.T @ s @ _P_XZ
    g = 2.0 * rho_i * (-coupling + coupling.T)
    return m, kk, g
