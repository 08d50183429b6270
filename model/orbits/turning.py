"""The rub fold and the grazing point of one speed, found directly instead of by stepping along a branch.

The rub branch is parametrised by its synchronous penetration
``q = sum |Z_1|^2 / c^2`` over the TDB gaps (``Z_1`` the first harmonic of
the rotor-minus-ring displacement, ``c`` the TDB clearance). Through the
fold ``q`` keeps changing the same way while the mass per disk turns. At
fixed ``q`` the orbit and its mass solve the harmonic balance with one more
equation, and the same bordered Jacobian gives ``dm/dq``. The minimum rub
unbalance is then the root of ``dm/dq``, found by stepping in ``q`` towards
lighter masses until ``dm/dq`` changes sign and closing the bracket by a
secant (Illinois) search, each point started from the last by its tangent.
Where the contact starts and ends within the revolution the branch has
kinks. At a kink ``dm/dq`` can jump sign: that corner is a local minimum of
the mass, taken as the fold when it lies near the fold of a neighbouring
speed. Kinks that stop the search make :func:`rub_fold` fall back on
continuation in mass and, last, on a scan down in mass.

Grazing, the largest mass with a contact-free orbit, is the root of
``max_theta |gap| - c`` along the free branch, found by a secant in the mass.

Both carry from one speed to the next (:mod:`relev.model.orbits.curves`), so
a whole speed grid costs a few Newton solves per speed.

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> from relev.model.orbits.balance import OrbitProblem
>>> rig, _, sm = load_models()
>>> pb = OrbitProblem(sm, harmonics=3)
>>> g = grazing(pb, 1000.0)
>>> g.converged, round(g.mass_kg * 1e3, 1)
(True, 17.2)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from relev.model.orbits.balance import Orbit, OrbitProblem
from relev.model.orbits.continuation import continue_orbits
from relev.model.orbits.harmonic_balance import NEWTON_TOL

GRAZING_TOL = 1e-5
"""Grazing is located to this fraction of the clearance."""
FOLD_TOL = 1e-6
"""The fold's ``dm/dq`` (g per unit of ``q``) is driven below this."""
MAX_SEARCH = 30
CORNER_WIDTH = 1e-6
"""A sign change of ``dm/dq`` over a bracket narrower than this fraction of ``q`` is a corner of the branch."""
CORNER_REACH = 0.05
"""A corner is the fold only within this fraction of the fold at a neighbouring speed."""
CORNER_NOTE = "a corner of the branch: dm/dq changes sign across a kink"
NO_START = "no rub orbit at the start"
PENETRATION_NEWTON = 10
SCAN_STEP_KG = 0.02e-3
MAX_SCAN = 200


@dataclass
class TurningPoint:
    """A fold or grazing orbit at one speed, with how it was found."""

    kind: str
    """``"fold"`` (the rub branch's minimum mass) or ``"grazing"``."""
    speed_rad_s: float
    mass_kg: float
    orbit: Orbit | None
    converged: bool
    solves: int
    note: str = ""
    previous: TurningPoint | None = field(default=None, repr=False)
    """The turning point at the speed this one was carried from (a secant to predict the next from)."""


def failed(kind: str, speed_rad_s: float, note: str, solves: int = 0) -> TurningPoint:
    return TurningPoint(kind, float(speed_rad_s), float("nan"), None, False, solves, note)


class Penetration:
    """``q(y)`` and its gradient in the problem's scaled unknowns."""

    def __init__(self, problem: OrbitProblem) -> None:
        nc = problem.basis.n_coef
        idx = [ch * nc + k for ch in range(problem.channels.n_z)[problem.channels.gap] for k in (1, 2)]
        self.index = np.array(idx)
        c = problem.sm.rig.tdb.clearance_m
        self.weight = (problem.scale[self.index] / c) ** 2

    def __call__(self, y: np.ndarray) -> float:
        return float(self.weight @ y[self.index] ** 2)

    def gradient(self, y: np.ndarray) -> np.ndarray:
        g = np.zeros_like(y)
        g[self.index] = 2.0 * self.weight * y[self.index]
        return g


def _bordered(
    problem: OrbitProblem, pen: Penetration, speed: float, q: float, y: np.ndarray, g: float, jacobian: bool = True
) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray] | None, float]:
    """Residual of the orbit at mass ``g`` (g) with penetration ``q``, a solve with its bordered Jacobian
    (None without ``jacobian``), and its max norm."""
    r, jac, dr_dg = problem.residual(y, speed, g * 1e-3, jacobian)
    f = np.append(r, pen(y) - q)
    norm = float(np.max(np.abs(f))) if np.all(np.isfinite(f)) else np.inf
    if jac is None:
        return f, None, norm
    gradient = pen.gradient(y)
    return f, lambda rhs: jac.solve_bordered(dr_dg, gradient, 0.0, rhs), norm


def at_penetration(
    problem: OrbitProblem, pen: Penetration, speed: float, q: float, y: np.ndarray, g: float
) -> tuple[np.ndarray, float, np.ndarray | None]:
    """Orbit and mass (g) with penetration ``q``, from ``(y, g)``, by Newton's method (a step is halved only where it
    multiplies the residual tenfold); returns the branch's tangent ``d(y, g)/dq`` there too, whose last entry is
    ``dm/dq`` (g), or None where Newton's method fails."""
    n = len(y)
    f, solve, norm = _bordered(problem, pen, speed, q, y, g)
    # from a first-order predictor Newton's method converges in a few steps where
    # it converges at all: a point that needs more is dropped for a shorter step
    for _ in range(PENETRATION_NEWTON):
        if norm < NEWTON_TOL:
            rhs = np.zeros(n + 1)
            rhs[n] = 1.0
            return y, g, solve(rhs)
        try:
            step = solve(f)
        except np.linalg.LinAlgError:
            break
        alpha = 1.0
        while True:
            yn, gn = y - alpha * step[:n], g - alpha * step[n]
            _, _, nn = _bordered(problem, pen, speed, q, yn, gn, jacobian=False)
            if nn < 10.0 * norm or alpha < 1e-2:
                break
            alpha *= 0.5
        if not np.isfinite(nn):
            break
        y, g, norm = yn, gn, nn
        f, solve, _ = _bordered(problem, pen, speed, q, y, g)
    return y, g, None


def rub_fold(
    problem: OrbitProblem, start: Orbit, rel_step: float = 0.04, near_kg: float | None = None, penetration: bool = True
) -> TurningPoint:
    """The fold of the rub branch through ``start``: the smallest mass per disk with a rub orbit at its speed.

    Searches in the penetration (:func:`fold_by_penetration`; skipped without
    ``penetration``); where that
    branch cannot be followed (a contact that comes and goes within the
    revolution puts kinks in it), follows the branch down in mass by
    pseudo-arclength continuation instead, and where that stalls at a kink,
    scans on down in mass in ``SCAN_STEP_KG`` steps. ``near_kg``: see :func:`fold_by_penetration`.
    """
    tp = fold_by_penetration(problem, start, rel_step, near_kg) if penetration else failed("fold", start.speed_rad_s, "")
    if tp.converged or tp.note == NO_START:
        return tp
    branch = continue_orbits(
        problem,
        "mass",
        start.speed_rad_s,
        start.mass_kg,
        0.0,
        start=start,
        direction=-1.0,
        max_step=1.0,
        max_points=80,
        until=lambda o: "" if o.in_contact else "left contact",
        max_folds=1,
    )
    solves = tp.solves + len(branch.orbits)
    if branch.folds:
        fold = branch.folds[0]
        orbit = branch.orbits[fold["index"]]
        return TurningPoint("fold", start.speed_rad_s, float(fold["mass_kg"]), orbit, True, solves, "by continuation in mass")
    # Where the branch has kinks (a contact over part of the revolution) the
    # tangent need not turn smoothly: a minimum of the mass inside the branch
    # is its fold all the same.
    masses = branch.parameter_values()
    k = int(np.argmin(masses)) if len(masses) else 0
    if 0 < k < len(masses) - 1:
        note = "the smallest mass along the branch (continuation in mass; the branch has kinks)"
        return TurningPoint("fold", start.speed_rad_s, float(masses[k]), branch.orbits[k], True, solves, note)
    # last, a plain scan down in mass from the lightest orbit reached: Newton's
    # method at fixed mass steps over kinks that stall the arclength corrector
    last = branch.orbits[k] if len(masses) else start
    steps = 0
    while steps < MAX_SCAN:
        steps += 1
        m = last.mass_kg - SCAN_STEP_KG
        o = problem.solve(last.speed_rad_s, m, tangent_predictor(problem, last, last.speed_rad_s, m))
        if not (o.converged and o.in_contact):
            break
        last = o
    solves += steps
    if last is start or steps == MAX_SCAN:
        return failed("fold", start.speed_rad_s, "; ".join(filter(None, (tp.note, f"continuation: {branch.stopped}"))), solves)
    note = f"an upper bound: the lightest rub a scan down in mass reaches in {SCAN_STEP_KG * 1e3:g} g steps"
    return TurningPoint("fold", start.speed_rad_s, float(last.mass_kg), last, True, solves, note)


def tangent_predictor(problem: OrbitProblem, orbit: Orbit, speed_rad_s: float, mass_kg: float) -> np.ndarray:
    """Scaled unknowns at ``(speed_rad_s, mass_kg)`` to first order from ``orbit``
    (the speed derivative by a forward difference)."""
    y = problem.scaled(orbit.coef)
    w0, m0 = orbit.speed_rad_s, orbit.mass_kg
    r, jac, dr_dg = problem.residual(y, w0, m0)
    rhs = dr_dg * (mass_kg - m0) * 1e3
    if speed_rad_s != w0:
        dw = 1e-6 * w0
        r2, _, _ = problem.residual(y, w0 + dw, m0, jacobian=False)
        rhs = rhs + (r2 - r) / dw * (speed_rad_s - w0)
    try:
        return y - jac.solve(rhs)
    except np.linalg.LinAlgError:
        return y


def fold_by_penetration(
    problem: OrbitProblem, start: Orbit, rel_step: float = 0.04, near_kg: float | None = None
) -> TurningPoint:
    """The rub fold through ``start`` by the penetration search of the module docstring.

    Steps down in ``q`` from ``start`` (first by ``rel_step`` of ``q``, then
    growing) until ``dm/dq`` changes sign, then closes the bracket. A corner
    of the branch (``dm/dq`` jumping sign) is a local minimum of the mass,
    and a heavy rub's branch can have one far above its fold: a corner is
    taken as the fold only within ``CORNER_REACH`` of ``near_kg`` (a fold
    known at a neighbouring speed), and never without it.
    """
    speed = start.speed_rad_s
    pen = Penetration(problem)
    y = problem.scaled(start.coef)
    q0 = pen(y)
    y, g, t = at_penetration(problem, pen, speed, q0, y, start.mass_kg * 1e3)
    solves = 1
    if t is None:
        return failed("fold", speed, NO_START, solves)
    s = float(t[-1])
    # ``s = dm/dq`` is positive on the stable rub above the fold: step down in q
    # while it is, and up while the start lies beyond the fold.
    direction = -1.0 if s > 0 else 1.0
    # each point (q, y, g, dm/dq, tangent)
    hi = (q0, y, g, s, t)
    lo = None
    q = q0
    while solves < MAX_SEARCH:
        dq = direction * rel_step * q
        q_new = q + dq
        if q_new <= 1.0:
            return failed("fold", speed, "reached grazing without a fold", solves)
        yp, gp = _predict(hi, dq)
        y2, g2, t2 = at_penetration(problem, pen, speed, q_new, yp, gp)
        solves += 1
        if t2 is None:
            rel_step *= 0.5
            if rel_step < 1e-3:
                return failed("fold", speed, "the rub branch could not be followed", solves)
            continue
        s2 = float(t2[-1])
        if np.sign(s2) != np.sign(hi[3]):
            lo = (q_new, y2, g2, s2, t2)
            break
        q, hi = q_new, (q_new, y2, g2, s2, t2)
        rel_step = min(1.5 * rel_step, 0.3)
    if lo is None:
        return failed("fold", speed, "no fold within the search", solves)
    return _close_bracket(problem, pen, speed, hi, lo, solves, near_kg)


def _predict(point: tuple, dq: float) -> tuple[np.ndarray, float]:
    """First-order predictor of ``(y, g)`` a change ``dq`` away along the branch from ``point``
    ``(q, y, g, dm/dq, tangent)``."""
    _, y, g, _, t = point
    return y + dq * t[:-1], g + dq * t[-1]


def _close_bracket(
    problem: OrbitProblem, pen: Penetration, speed: float, a: tuple, b: tuple, solves: int, near_kg: float | None
) -> TurningPoint:
    """Illinois search for ``dm/dq = 0`` between ``a`` and ``b`` (each ``(q, y, g, dm/dq, tangent)``)."""
    side = 0
    best = a
    corner = False
    while solves < MAX_SEARCH:
        qa, sa = a[0], a[3]
        qb, sb = b[0], b[3]
        q = (qa * sb - qb * sa) / (sb - sa)
        start = a if abs(q - qa) < abs(q - qb) else b
        yp, gp = _predict(start, q - start[0])
        y, g, t = at_penetration(problem, pen, speed, q, yp, gp)
        solves += 1
        if t is None:
            return failed("fold", speed, "a point in the fold's bracket did not converge", solves)
        s = float(t[-1])
        best = (q, y, g, s, t)
        if abs(s) < FOLD_TOL:
            break
        if abs(qb - qa) < CORNER_WIDTH * q:
            # ``dm/dq`` jumps sign inside a bracket this narrow: the smallest
            # mass sits at a corner of the branch (a contact arc that opens or
            # closes), and the lighter end of the bracket is that minimum
            corner = True
            best = min((a, b, best), key=lambda point: point[2])
            break
        if np.sign(s) == np.sign(sa):
            a = best
            if side == -1:
                b = (qb, b[1], b[2], sb * 0.5, b[4])
            side = -1
        else:
            b = best
            if side == 1:
                a = (qa, a[1], a[2], sa * 0.5, a[4])
            side = 1
    _, y, g, s, _ = best
    orbit = problem.orbit(y, speed, g * 1e-3, True, solves, 0.0)
    corner = corner and near_kg is not None and abs(g * 1e-3 - near_kg) <= CORNER_REACH * near_kg
    ok = (corner or abs(s) < 1e3 * FOLD_TOL) and orbit.in_contact
    note = f"dm/dq {s:.2g} at the end" if not ok else CORNER_NOTE if corner else ""
    return TurningPoint("fold", float(speed), float(g) * 1e-3, orbit, ok, solves, note)


def _graze_excess(orbit: Orbit, clearance: float) -> float:
    return float(orbit.tdb_radius_m(256).max()) / clearance - 1.0


def grazing(
    problem: OrbitProblem, speed_rad_s: float, start: Orbit | None = None, first_mass_kg: float | None = None
) -> TurningPoint:
    """The largest mass per disk with a contact-free orbit at ``speed_rad_s``, from ``start`` on the free branch
    and at ``first_mass_kg`` (default: ``start``'s mass, or 2 g without a start).

    A secant search in the mass on the contact-free model, kept inside the
    bracket it has found; a mass whose orbit does not converge is taken as
    beyond grazing.
    """
    # At grazing the contact carries no force, so the orbit is that of the rotor
    # without contact: solving that smooth problem avoids the contact's onset,
    # where Newton's method stalls.
    softening = problem.contact_softening
    problem.contact_softening = 0.0
    try:
        return _grazing(problem, speed_rad_s, start, first_mass_kg)
    finally:
        problem.contact_softening = softening


def _grazing(problem: OrbitProblem, speed_rad_s: float, start: Orbit | None, first_mass_kg: float | None) -> TurningPoint:
    c = problem.sm.rig.tdb.clearance_m
    m = first_mass_kg if first_mass_kg is not None else start.mass_kg if start is not None else 2e-3
    o = problem.solve(speed_rad_s, m, start)
    points: list[tuple[float, float, Orbit]] = []
    lo = hi = float("nan")
    for solves in range(1, MAX_SEARCH + 1):
        if o.converged:
            h = _graze_excess(o, c)
            if abs(h) < GRAZING_TOL:
                return TurningPoint("grazing", float(speed_rad_s), float(m), o, True, solves)
            points.append((m, h, o))
            lo, hi = (m, hi) if h < 0 else (lo, m)
            if len(points) == 1:
                # the free orbit grows about linearly in the mass; aim a little short
                m = m / (1.0 + h) * (0.97 if h < 0 else 1.0)
            else:
                (m1, h1, _), (m2, h2, _) = points[-2:]
                m = m2 - h2 * (m2 - m1) / (h2 - h1)
        else:
            hi = m
            m = 0.5 * (lo + m) if np.isfinite(lo) else 0.5 * m
        if np.isfinite(lo) and np.isfinite(hi) and not lo < m < hi:
            m = 0.5 * (lo + hi)
        if not points:
            return failed("grazing", speed_rad_s, "no free orbit at the start", solves)
        near = min(points, key=lambda p: abs(p[0] - m))[2]
        o = problem.solve(speed_rad_s, m, near)
    return failed("grazing", speed_rad_s, "no convergence", MAX_SEARCH)
