"""Design of the AMB axis controller with the ``control`` package.

The structure is fixed by the rig file (sensor filter, lead stage, derivative
filter, integral corner); the design solves for the proportional and
derivative gains so that one closed axis has exactly the rig's equivalent
stiffness ``k_me`` and damping ``c_me`` at the design frequency:

``Re H(jw0) = k_me`` and ``Im H(jw0) / w0 = c_me``, with
``H = ki A(s) C(s) - kx`` the restoring force per unit displacement
(actuator ``A``, controller ``C``).

Why 840 rad/s: the paper's linear analysis (its Figure 2) applies ``k_me`` and
``c_me`` as synchronous bearing coefficients and all of its contact studies
sit at the first flexural critical near 840 rad/s, so that is where the real
loop must present those coefficients. Behind the 250 Hz actuator this needs
about 98 degrees of controller phase lead at 840 rad/s, more than a PID can
give; hence the lead stage.

Examples
--------
>>> from relev.model.rig import load_rig
>>> g = design_controller(load_rig())
>>> round(g.proportional_a_m, -1) > 0
True
"""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np

from relev.model.amb import linearisation
from relev.model.controller import actuator_rate_rad_s
from relev.model.rig import Rig
from relev.model.rig_parts import ControllerGains


def _fixed_chain(g: ControllerGains, wa: float) -> ct.TransferFunction:
    """Actuator, sensor filter and lead: the parts the design does not choose."""
    s = ct.tf("s")
    ws = 2 * np.pi * g.sensor_filter_hz
    sensor = ws**2 / (s**2 + np.sqrt(2) * ws * s + ws**2)
    lead = (1 + s / (2 * np.pi * g.lead_zero_hz)) / (1 + s / (2 * np.pi * g.lead_pole_hz))
    actuator = wa / (s + wa)
    return sensor * lead * actuator


def design_controller(
    rig: Rig,
    design_frequency_rad_s: float | None = None,
    integral_corner_hz: float | None = None,
) -> ControllerGains:
    """Proportional, integral and derivative gains meeting ``k_me``, ``c_me``.

    Parameters
    ----------
    rig
        Supplies the AMB data, targets and the fixed controller structure.
    design_frequency_rad_s
        Frequency of the match (rad/s); defaults to the rig's stored value.
    integral_corner_hz
        ``ki = kp * 2 pi f_i`` (Hz); defaults to the ratio of the stored gains.

    Returns
    -------
    ControllerGains
        The rig's controller with the designed proportional (A/m), integral
        (A/(m s)) and derivative (A s/m) gains and the design frequency (rad/s).

    Raises
    ------
    ValueError
        If the targets need a negative proportional or derivative gain with
        this structure (not enough phase lead).
    """
    g = rig.controller
    w0 = design_frequency_rad_s or g.design_frequency_rad_s
    if integral_corner_hz is None:
        integral_corner_hz = g.integral_a_m_s / g.proportional_a_m / (2 * np.pi)
    wi = 2 * np.pi * integral_corner_hz
    ki, kx = linearisation(rig.amb)
    wa = actuator_rate_rad_s(rig.amb)
    s0 = 1j * w0
    chain = complex(_fixed_chain(g, wa)(s0))
    target = rig.amb.equivalent_stiffness_n_m + 1j * w0 * rig.amb.equivalent_damping_n_s_m
    # H = -ki * chain * u/y - kx with u/y = -(kp (1 + wi/s) + kd s/(1 + s/wd))
    z = (target + kx) / (ki * chain)
    wd = 2 * np.pi * g.derivative_filter_hz
    p_part = 1 + wi / s0
    d_part = s0 / (1 + s0 / wd)
    m = np.array([[p_part.real, d_part.real], [p_part.imag, d_part.imag]])
    kp, kd = np.linalg.solve(m, [z.real, z.imag])
    if kp <= 0 or kd <= 0:
        raise ValueError(f"k_me/c_me at {w0:g} rad/s need kp={kp:.4g}, kd={kd:.4g}: the structure lacks phase lead")
    return dataclasses.replace(
        g,
        proportional_a_m=float(kp),
        integral_a_m_s=float(kp * wi),
        derivative_a_s_m=float(kd),
        design_frequency_rad_s=float(w0),
    )


def controller_tf(g: ControllerGains) -> ct.TransferFunction:
    """The designed controller ``u/y`` as a python-control transfer function."""
    s = ct.tf("s")
    ws = 2 * np.pi * g.sensor_filter_hz
    wd = 2 * np.pi * g.derivative_filter_hz
    sensor = ws**2 / (s**2 + np.sqrt(2) * ws * s + ws**2)
    lead = (1 + s / (2 * np.pi * g.lead_zero_hz)) / (1 + s / (2 * np.pi * g.lead_pole_hz))
    pid = g.proportional_a_m + g.integral_a_m_s / s + g.derivative_a_s_m * s / (1 + s / wd)
    return -pid * lead * sensor


def gains_toml(g: ControllerGains) -> str:
    """The ``[controller]`` table to store in a rig file."""
    return (
        "[controller]\n"
        f"proportional_a_m = {g.proportional_a_m:.6g}\n"
        f"integral_a_m_s = {g.integral_a_m_s:.6g}\n"
        f"derivative_a_s_m = {g.derivative_a_s_m:.6g}\n"
        f"derivative_filter_hz = {g.derivative_filter_hz:g}\n"
        f"lead_zero_hz = {g.lead_zero_hz:g}\n"
        f"lead_pole_hz = {g.lead_pole_hz:g}\n"
        f"sensor_filter_hz = {g.sensor_filter_hz:g}\n"
        f"design_frequency_rad_s = {g.design_frequency_rad_s:g}\n"
    )
