"""Active magnetic bearing: force law (paper eq. 7), axes and linearisation.

Each AMB has two orthogonal control axes at the angles of the rig file,
measured from the vertical. Coordinates are x horizontal, y vertical up, so
an axis at angle ``phi`` has unit vector ``(sin phi, cos phi)``. Along an axis,
with rotor displacement ``q`` and control current ``i`` (positive pulls the
rotor towards the positive coil),

``f = km [ (i0 + i)^2 / (c - q)^2 - (i0 - i)^2 / (c + q)^2 ]``.

The current is limited to ``|i| <= i0``: beyond that a coil current would have
to be negative, which a unipolar amplifier cannot deliver.

Examples
--------
>>> from relev.model.rig import load_rig
>>> amb = load_rig().amb
>>> ki, kx = linearisation(amb)
>>> round(ki, 1), round(kx / 1e5, 2)
(134.6, 6.25)
>>> round(float(axis_force(amb, 0.0, amb.bias_current_a)), 0)
500.0
"""

from __future__ import annotations

import numpy as np

from relev.model.rig_parts import AmbParams


def axis_vectors(amb: AmbParams) -> np.ndarray:
    """``(2, 2)`` array whose rows are the unit vectors of the control axes in (x, y)."""
    phi = np.deg2rad(np.asarray(amb.axis_angles_from_vertical_deg))
    return np.column_stack([np.sin(phi), np.cos(phi)])


def axis_force(amb: AmbParams, q_m: np.ndarray | float, i_a: np.ndarray | float) -> np.ndarray:
    """Nonlinear force along a control axis (eq. 7), current saturated at ±i0."""
    km, c, i0 = amb.force_coefficient_n_m2_a2, amb.clearance_m, amb.bias_current_a
    i = np.clip(i_a, -i0, i0)
    q = np.asarray(q_m)
    return km * ((i0 + i) ** 2 / (c - q) ** 2 - (i0 - i) ** 2 / (c + q) ** 2)


def linearisation(amb: AmbParams) -> tuple[float, float]:
    """Force/current and force/displacement gains at the centre.

    Returns
    -------
    ki_n_a, kx_n_m
        ``df/di`` and ``df/dq`` at ``q = i = 0``. ``kx_n_m`` is positive: the
        force grows towards the nearer pole, a negative stiffness of
        ``-kx_n_m`` on the rotor.
    """
    km, c, i0 = amb.force_coefficient_n_m2_a2, amb.clearance_m, amb.bias_current_a
    return 4.0 * km * i0 / c**2, 4.0 * km * i0**2 / c**3


def capacity_n(amb: AmbParams) -> float:
    """Largest centred force of one axis: ``4 km i0^2 / c^2``."""
    return 4.0 * amb.force_coefficient_n_m2_a2 * amb.bias_current_a**2 / amb.clearance_m**2
