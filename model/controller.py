"""The AMB feedback loop of one control axis as plain state-space arrays.

Per axis, displacement ``y`` goes through a second-order Butterworth sensor
filter and a lead stage, then a PID with filtered derivative gives the current
command ``u``; the amplifier/actuator is a first-order lag at the rig's break
frequency.

Five controller states per axis and one (the current) for the actuator. The gains are data read from the rig
(``[controller]``), designed by :mod:`relev.analysis.amb_design`.

Examples
--------
>>> from relev.model.rig import load_rig
>>> ctl = controller_ss(load_rig().controller)
>>> [m.shape for m in ctl]
[(5, 5), (5, 1), (1, 5), (1, 1)]
"""

from __future__ import annotations

import numpy as np

from relev.model.rig_parts import AmbParams, ControllerGains

INTEGRAL_STATE = 3
"""Index of the PID's integral (m s) among an axis's controller states."""


def _series(
    first: tuple[np.ndarray, ...], second: tuple[np.ndarray, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State-space of ``second(first(.))`` for SISO blocks."""
    a1, b1, c1, d1 = first
    a2, b2, c2, d2 = second
    n1, n2 = a1.shape[0], a2.shape[0]
    a = np.zeros((n1 + n2, n1 + n2))
    a[:n1, :n1] = a1
    a[n1:, :n1] = b2 @ c1
    a[n1:, n1:] = a2
    b = np.vstack([b1, b2 @ d1])
    c = np.hstack([d2 @ c1, c2])
    return a, b, c, d2 @ d1


def controller_ss(g: ControllerGains) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` from sensor displacement (m) to current command (A).

    The chain is sensor filter -> lead -> PID with filtered derivative, with
    states ``[y_f, y_f', lead, integral, derivative filter]``.
    """
    ws = 2.0 * np.pi * g.sensor_filter_hz
    wz = 2.0 * np.pi * g.lead_zero_hz
    wp = 2.0 * np.pi * g.lead_pole_hz
    wd = 2.0 * np.pi * g.derivative_filter_hz
    sensor = (
        np.array([[0.0, 1.0], [-(ws**2), -np.sqrt(2.0) * ws]]),
        np.array([[0.0], [ws**2]]),
        np.array([[1.0, 0.0]]),
        np.zeros((1, 1)),
    )
    # (1 + s/wz)/(1 + s/wp) = (wp/wz) (1 + (wz - wp)/(s + wp))
    lead = (
        np.array([[-wp]]),
        np.array([[1.0]]),
        np.array([[wp / wz * (wz - wp)]]),
        np.array([[wp / wz]]),
    )
    # kd s/(1 + s/wd) = kd wd (1 - wd/(s + wd)); u = -(P + I + D).
    kp, ki, kd = g.proportional_a_m, g.integral_a_m_s, g.derivative_a_s_m
    pid = (
        np.array([[0.0, 0.0], [0.0, -wd]]),
        np.array([[1.0], [1.0]]),
        -np.array([[ki, -kd * wd**2]]),
        -np.array([[kp + kd * wd]]),
    )
    return _series(_series(sensor, lead), pid)


def actuator_rate_rad_s(amb: AmbParams) -> float:
    """Break frequency of the amplifier/coil lag."""
    return 2.0 * np.pi * amb.actuator_bandwidth_hz


def controller_frequency_response(g: ControllerGains, w_rad_s: np.ndarray) -> np.ndarray:
    """Complex gain (A/m) of the controller alone at the frequencies ``w``."""
    a, b, c, d = controller_ss(g)
    s = 1j * np.asarray(w_rad_s, dtype=float)
    eye = np.eye(a.shape[0])
    return np.array([(c @ np.linalg.solve(si * eye - a, b) + d)[0, 0] for si in s])


def bearing_impedance(amb: AmbParams, g: ControllerGains, w_rad_s: np.ndarray, ki_n_a: float, kx_n_m: float) -> np.ndarray:
    """Complex restoring force per unit displacement of one closed axis.

    ``H(jw) = -ki * A(jw) * C(jw) - kx``: its real part is the equivalent
    stiffness and its imaginary part over ``w`` the equivalent damping.
    """
    w = np.asarray(w_rad_s, dtype=float)
    wa = actuator_rate_rad_s(amb)
    act = wa / (1j * w + wa)
    return -ki_n_a * act * controller_frequency_response(g, w) - kx_n_m
