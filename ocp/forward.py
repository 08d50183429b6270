"""The OCP model run forward in time: what its discretisation makes of given inputs.

The OCP imposes, node by node, ``x+ = Phi x + G0 w + G1 w+`` with ``w+`` the
nonlinear terms at the new node, the contact force among them, paired with
the gap through the compliance ``h``. Run forward with fixed inputs, each
step is that same implicit equation in ``w+``, with the contact force the
Hertz force at the penetration (the complementarity pair at zero relaxation).
It is solved by a Powell hybrid method from the previous step's ``w``.

This says which node spacing the contact needs. From the 22 g rub with no
inputs, over three revolutions, at 96 intervals per revolution the mean rub
force is within 0.5 % of the full simulator's and its peak within 0.6 %; at
the outer grid of 12 per revolution and at 24 the peak is 2.8 and 4.4 times
the simulator's, and at 48 the step equations do not converge (see
``tests/test_ocp_model.py``).

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> from relev.ocp.case import load_case
>>> from relev.ocp.start import prepare
>>> case = load_case("m22g")
>>> rig, rotor, sm = load_models()
>>> su = prepare(case, rig, rotor, sm)
>>> run = run_model(su.model, su.x_init, case.revolution_s / 96 * np.arange(97))
>>> bool(run.converged.all()), 900.0 < float(run.lam_n.sum(axis=0).mean()) < 1400.0  # the 1.1 kN one-sided rub
(True, True)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.optimize as so

from relev.model.contact import invert
from relev.ocp.dynamics import OcpModel
from relev.ocp.problem import W_FLOORS

RESIDUAL_TOL = 1e-6
"""Largest step residual accepted, in units of :data:`relev.ocp.problem.W_FLOORS`."""


@dataclass
class ModelRun:
    times_s: np.ndarray
    x: np.ndarray
    """States at ``times_s``, ``(n_x, n)``."""
    lam_n: np.ndarray
    """Normal contact force at each TDB (N), ``(2, n)``."""
    converged: np.ndarray
    """Per step: the implicit step equations were solved."""


def run_model(
    om: OcpModel, x0: np.ndarray, times_s: np.ndarray, controls: Callable[[float], np.ndarray] | None = None
) -> ModelRun:
    """Step the OCP model from ``x0`` through ``times_s`` (any spacing).

    ``controls(t)`` returns the 8 OCP controls (AMB additive currents in A,
    piston demands per axis in m) at time ``t`` after the start; zero without it.
    """
    c_out = om.output_map
    w_fn = om.nonlinear_function()
    ct, a, b = om.rig.tdb.clearance_m, om.law.a, om.law.b

    def contact(y: np.ndarray, guess: np.ndarray) -> np.ndarray:
        rel = y[12:16] - y[16:20]
        r = np.hypot(rel[0::2], rel[1::2])
        return np.array([invert(float(r[j] - ct), a, b, float(guess[j])) for j in range(2)])

    def u_at(t: float) -> np.ndarray:
        return np.zeros(8) if controls is None else np.asarray(controls(t), dtype=float)

    def residual(v: np.ndarray, x_free: np.ndarray, g1: np.ndarray, lam: np.ndarray, u1: np.ndarray) -> np.ndarray:
        """The step equation ``w+ = w(y+, lambda+, u+)`` in ``w+ = v * W_FLOORS``."""
        wn = v * W_FLOORS
        y = c_out @ (x_free + g1 @ wn)
        return (wn - np.asarray(w_fn(y, contact(y, lam), u1)).ravel()) / W_FLOORS

    n = len(times_s)
    xs = np.zeros((om.n_x, n))
    lams = np.zeros((2, n))
    ok = np.ones(n, dtype=bool)
    x = np.asarray(x0, dtype=float).copy()
    lam = contact(c_out @ x, np.zeros(2))
    w = np.asarray(w_fn(c_out @ x, lam, u_at(float(times_s[0])))).ravel()
    xs[:, 0], lams[:, 0] = x, lam
    mats: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for k in range(1, n):
        h = float(times_s[k] - times_s[k - 1])
        key = round(h, 15)
        if key not in mats:
            mats[key] = om.discretise(h)
        phi, g0, g1 = mats[key]
        u1 = u_at(float(times_s[k]))
        x_free = phi @ x + g0 @ w

        sol = so.root(residual, w / W_FLOORS, args=(x_free, g1, lam, u1), method="hybr", options={"xtol": 1e-12})
        # judged by the residual: hybr's own flag also reports a stalled last digit
        ok[k] = float(np.max(np.abs(residual(sol.x, x_free, g1, lam, u1)))) < RESIDUAL_TOL
        w = sol.x * W_FLOORS
        x = x_free + g1 @ w
        lam = contact(c_out @ x, lam)
        xs[:, k], lams[:, k] = x, lam
    return ModelRun(np.asarray(times_s, dtype=float), xs, lams, ok)


__all__ = ["ModelRun", "run_model"]
