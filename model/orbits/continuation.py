"""Pseudo-arclength continuation of orbits in the unbalance mass or the speed, through folds.

Each step predicts along the branch's tangent in (coefficients, parameter)
and corrects with Newton's method on the residual plus the arclength
condition, so the branch is followed where the parameter turns back. A fold
is where the tangent's parameter component changes sign; its parameter is
the extremum of the parabola through the three points around the turn.

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> from relev.model.orbits.balance import OrbitProblem
>>> rig, _, sm = load_models()
>>> branch = continue_orbits(OrbitProblem(sm, harmonics=3), "mass", 1000.0, 2e-3, stop=4e-3)
>>> bool(branch.parameter_values()[-1] >= 4e-3), branch.folds
(True, [])
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from relev.model.orbits.harmonic_balance import MAX_NEWTON, NEWTON_TOL, HarmonicBalance, PeriodicSolution
from relev.model.orbits.jacobian import LowRankJacobian

MAX_TURN_DEG = 30.0
"""The most the tangent may turn in one step."""
COS_MAX_TURN = float(np.cos(np.radians(MAX_TURN_DEG)))
SHORTEST_CHECKED_STEP = 0.02
CYCLING_FACTOR = 30.0
"""A corrector whose residual climbs to this multiple of the smallest it has reached is given up:
near the contact's kinks such a corrector cycles between pieces of the branch, and a shorter
step is taken at once instead of after the full count of iterations."""
PARAMETER_UNITS = {"mass": 1e-3, "speed": 100.0}
"""The continuation parameter is solved in g (mass per disk) or in 100 rad/s (speed)."""


@dataclass
class Branch:
    """Orbits along a branch, in order, with the folds found between them."""

    parameter: str
    fixed_value: float
    """The other parameter's value: the speed (rad/s) for a mass branch, the mass (kg) for a speed branch."""
    orbits: list[PeriodicSolution] = field(default_factory=list)
    folds: list[dict[str, float]] = field(default_factory=list)
    stopped: str = ""

    def parameter_values(self) -> np.ndarray:
        """The parameter (kg or rad/s, SI) at each orbit."""
        return np.array([o.mass_kg if self.parameter == "mass" else o.speed_rad_s for o in self.orbits])


def _residual_fn(
    problem: HarmonicBalance, parameter: str, fixed: float
) -> Callable[[np.ndarray, float], tuple[np.ndarray, LowRankJacobian, np.ndarray]]:
    unit = PARAMETER_UNITS[parameter]
    if parameter == "mass":

        def f(y: np.ndarray, p: float) -> tuple[np.ndarray, LowRankJacobian, np.ndarray]:
            r, jac, dr_dg = problem.residual(y, fixed, p * unit)
            return r, jac, dr_dg

        return f
    if parameter != "speed":
        raise ValueError(f"parameter must be 'mass' or 'speed', not {parameter!r}")

    def g(y: np.ndarray, p: float) -> tuple[np.ndarray, LowRankJacobian, np.ndarray]:
        r, jac, _ = problem.residual(y, p * unit, fixed)
        dp = 1e-6 * max(abs(p), 1.0)
        r2, _, _ = problem.residual(y, (p + dp) * unit, fixed, jacobian=False)
        return r, jac, (r2 - r) / dp

    return g


def continue_orbits(
    problem: HarmonicBalance,
    parameter: str,
    fixed_value: float,
    start_value: float,
    stop: float,
    start: PeriodicSolution | None = None,
    step: float | None = None,
    max_step: float | None = None,
    max_points: int = 400,
    direction: float | None = None,
    until: Callable[[PeriodicSolution], str] | None = None,
    max_folds: int | None = None,
) -> Branch:
    """Follow the branch through ``start`` (or the linear orbit) from ``start_value`` towards ``stop``.

    Parameters
    ----------
    problem
        The orbit problem.
    parameter
        ``"mass"`` (per disk, kg; the speed is ``fixed_value`` rad/s) or
        ``"speed"`` (rad/s; the mass per disk is ``fixed_value`` kg).
    start_value, stop
        Where the branch starts and the parameter value that ends it (SI).
    start
        An orbit at ``start_value`` to start from (default: solved from the linear response).
    step, max_step
        First and largest arclength step in scaled units (default 0.2 and 2).
    max_points
        The most orbits kept.
    direction
        The sign of the parameter's first step (default: towards ``stop``).
    until
        Called on each new orbit; a non-empty string ends the branch with that reason.
    max_folds
        End the branch once it has passed this many folds (default: follow it on).

    Returns
    -------
    Branch
        ``stopped`` says why it ended: ``"reached"`` the stop value,
        ``"returned"`` below the start, a step that would not converge,
        ``until``'s reason, ``"folds"`` (``max_folds`` passed), or the point cap.
    """
    unit = PARAMETER_UNITS[parameter]
    f = _residual_fn(problem, parameter, fixed_value)
    speed, mass = (fixed_value, start_value) if parameter == "mass" else (start_value, fixed_value)
    first = start if start is not None else problem.solve(speed, mass)
    branch = Branch(parameter, float(fixed_value))
    if not first.converged:
        branch.stopped = f"no converged orbit at the start ({first.residual:.2g})"
        return branch
    branch.orbits.append(first)
    y = problem.scaled(first.coef)
    p = start_value / unit
    p_stop = stop / unit
    sign = np.sign(p_stop - p) if direction is None else np.sign(direction)
    ds = step or 0.2
    ds_max = max_step or 2.0
    tangent = _tangent(f, y, p, None, sign)
    arc = [0.0]
    while len(branch.orbits) < max_points:
        yp, pp = y + ds * tangent[:-1], p + ds * tangent[-1]
        yn, pn, ok, it = _correct(f, yp, pp, tangent)
        # A corrector that lands behind the last point, or where the branch
        # turns by more than MAX_TURN_DEG, may have jumped across a sharp fold
        # onto another part of the branch: take the step shorter instead.
        # Below SHORTEST_CHECKED_STEP the turn is taken as a kink of the branch
        # (a contact that starts or ends within the revolution).
        new_tangent = _tangent(f, yn, pn, tangent, None) if ok else tangent
        ahead = float(np.append(yn - y, pn - p) @ tangent) > 0.0 and float(new_tangent @ tangent) > COS_MAX_TURN
        ok = ok and (ahead or ds < SHORTEST_CHECKED_STEP)
        if not ok:
            ds *= 0.5
            if ds < 1e-4:
                branch.stopped = "a step would not converge"
                break
            continue
        orbit = problem.orbit(yn, *((fixed_value, pn * unit) if parameter == "mass" else (pn * unit, fixed_value)), True, it, 0.0)
        branch.orbits.append(orbit)
        arc.append(arc[-1] + ds)
        if np.sign(new_tangent[-1]) != np.sign(tangent[-1]) and len(branch.orbits) >= 3:
            branch.folds.append(_fold(branch, arc, unit, parameter))
        y, p, tangent = yn, pn, new_tangent
        if max_folds is not None and len(branch.folds) >= max_folds:
            branch.stopped = "folds"
            break
        if (p - p_stop) * sign >= 0:
            branch.stopped = "reached"
            break
        if (p - start_value / unit) * sign < -abs(p_stop - start_value / unit):
            branch.stopped = "returned"
            break
        reason = until(orbit) if until else ""
        if reason:
            branch.stopped = reason
            break
        ds = min(ds * (1.5 if it <= 3 else 1.0 if it <= 6 else 0.6), ds_max)
    else:
        branch.stopped = f"point cap of {max_points}"
    return branch


def _tangent(f: Callable, y: np.ndarray, p: float, previous: np.ndarray | None, sign: float | None) -> np.ndarray:
    _r, jac, dr_dp = f(y, p)
    n = len(y)
    if previous is None:
        t = np.zeros(n + 1)
        t[:n] = jac.solve(-dr_dp)
        t[n] = 1.0
        t *= sign / np.linalg.norm(t)
        return t
    rhs = np.zeros(n + 1)
    rhs[n] = 1.0
    t = jac.solve_bordered(dr_dp, previous[:-1], previous[-1], rhs)
    return t / np.linalg.norm(t)


def _correct(f: Callable, y: np.ndarray, p: float, tangent: np.ndarray) -> tuple[np.ndarray, float, bool, int]:
    y0, p0 = y.copy(), p
    best = np.inf
    for it in range(1, MAX_NEWTON // 4 + 1):
        r, jac, dr_dp = f(y, p)
        arc = float(tangent[:-1] @ (y - y0) + tangent[-1] * (p - p0))
        norm = max(float(np.max(np.abs(r))), abs(arc))
        if norm < NEWTON_TOL:
            return y, p, True, it - 1
        if norm > CYCLING_FACTOR * best:
            return y, p, False, it
        best = min(best, norm)
        step = jac.solve_bordered(dr_dp, tangent[:-1], tangent[-1], np.concatenate([r, [arc]]))
        if not np.all(np.isfinite(step)):
            return y, p, False, it
        y = y - step[:-1]
        p = p - step[-1]
    r, _, _ = f(y, p)
    return y, p, bool(np.max(np.abs(r)) < NEWTON_TOL), MAX_NEWTON // 4


def _fold(branch: Branch, arc: list[float], unit: float, parameter: str) -> dict[str, float]:
    """The parameter's extremum on the parabola through the last three points, and the index of the orbit nearest it."""
    s = np.array(arc[-3:])
    pv = branch.parameter_values()[-3:] / unit
    coef = np.polyfit(s - s[1], pv, 2)
    if coef[0] != 0.0:
        s_star = -coef[1] / (2 * coef[0])
        p_star = float(np.polyval(coef, np.clip(s_star, s[0] - s[1], s[2] - s[1])))
    else:
        p_star = float(pv[1])
    return {parameter + ("_kg" if parameter == "mass" else "_rad_s"): p_star * unit, "index": len(branch.orbits) - 2}
