"""Turning points carried along a speed grid, and orbits carried to another speed or mass.

A fold or grazing point found at one speed (:mod:`relev.model.orbits.turning`)
starts the search at the next, extrapolated from the last two points found
where there are two; a step that fails is taken in halves. The rub
orbit at the seed's mass is carried along too, as a fallback start where a
fold does not carry (a heavy rub is a full rub, smooth to follow).

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> from relev.model.orbits.balance import OrbitProblem
>>> from relev.model.orbits.turning import grazing
>>> rig, _, sm = load_models()
>>> pb = OrbitProblem(sm, harmonics=3)
>>> line = track(grazing_near, pb, grazing(pb, 1000.0), [1000.0, 1050.0])
>>> [round(tp.mass_kg * 1e3, 1) for tp in line.values()]
[17.2, 20.9]
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from relev.model.orbits.balance import Orbit, OrbitProblem
from relev.model.orbits.forked import Speculation, can_fork
from relev.model.orbits.turning import (
    Penetration,
    TurningPoint,
    at_penetration,
    failed,
    grazing,
    rub_fold,
    tangent_predictor,
)

MAX_SPEED_STEP_RAD_S = 25.0
"""A turning point is carried in speed steps of at most this."""


def _outwards(speeds_rad_s: list[float] | np.ndarray, w0: float) -> tuple[list[float], list[float]]:
    """The speeds from ``w0`` up, and those below it from ``w0`` down: the two ways a curve is carried."""
    above = sorted(float(w) for w in speeds_rad_s if w >= w0)
    below = sorted((float(w) for w in speeds_rad_s if w < w0), reverse=True)
    return above, below


def fold_near(problem: OrbitProblem, speed_rad_s: float, last: TurningPoint) -> TurningPoint:
    """The rub fold at ``speed_rad_s``, started from the fold ``last`` at another speed.

    The start is the orbit at the penetration extrapolated from ``last`` and
    the fold before it, or else ``last``'s orbit carried at its own
    penetration (the branch has an orbit at every ``q``, whichever way the
    fold moves), or else at 1.05 of its mass. A corner of the branch within
    ``CORNER_REACH`` of ``last``'s mass is taken as the fold.
    """
    assert last.orbit is not None
    pen = Penetration(problem)
    y0 = problem.scaled(last.orbit.coef)
    q0, g0 = pen(y0), last.mass_kg * 1e3
    t = None
    f = _secant(last, speed_rad_s)
    if f is not None:
        # the fold moves smoothly with speed: extrapolate the last two in orbit, mass and penetration
        before = last.previous
        y1 = problem.scaled(before.orbit.coef)
        q = q0 + f * (q0 - pen(y1))
        if q > 1.0:
            y, g, t = at_penetration(problem, pen, speed_rad_s, q, y0 + f * (y0 - y1), g0 + f * (g0 - before.mass_kg * 1e3))
    if t is None:
        y, g, t = at_penetration(problem, pen, speed_rad_s, q0, y0, g0)
    ok = t is not None
    start = problem.orbit(y, speed_rad_s, g * 1e-3, True, 0, 0.0)
    if not ok:
        start = problem.solve(speed_rad_s, 1.05 * last.mass_kg, last.orbit)
        if not (start.converged and start.in_contact):
            return failed("fold", speed_rad_s, "the previous fold did not carry", 2)
    tp = rub_fold(problem, start, near_kg=last.mass_kg)
    tp.solves += 1 if ok else 2
    return tp


def grazing_near(problem: OrbitProblem, speed_rad_s: float, last: TurningPoint) -> TurningPoint:
    """Grazing at ``speed_rad_s``, started from ``last``'s orbit at another speed and at the mass
    extrapolated from the last two grazing points (``last``'s own without an earlier one)."""
    assert last.orbit is not None
    mass = last.mass_kg
    f = _secant(last, speed_rad_s)
    if f is not None:
        mass = max(last.mass_kg + f * (last.mass_kg - last.previous.mass_kg), 0.5 * last.mass_kg)
    return grazing(problem, speed_rad_s, last.orbit, mass)


def _secant(last: TurningPoint, speed_rad_s: float) -> float | None:
    """How far ``speed_rad_s`` lies beyond ``last`` in steps from the point it was carried from
    (None without such a point)."""
    before = last.previous
    if before is None or before.orbit is None or before.speed_rad_s == last.speed_rad_s:
        return None
    return (speed_rad_s - last.speed_rad_s) / (last.speed_rad_s - before.speed_rad_s)


def track(
    near: Callable[[OrbitProblem, float, TurningPoint], TurningPoint],
    problem: OrbitProblem,
    start: TurningPoint,
    speeds_rad_s: list[float] | np.ndarray,
    max_speed_step_rad_s: float = MAX_SPEED_STEP_RAD_S,
) -> dict[float, TurningPoint]:
    """The turning point found by ``near`` (:func:`fold_near` or :func:`grazing_near`) at each
    of ``speeds_rad_s``, carried from ``start``.

    The speeds are visited outwards from ``start``'s speed, each from the
    last one found; a speed step that fails, or is larger than
    ``max_speed_step_rad_s``, is taken in halves.
    """
    out: dict[float, TurningPoint] = {}
    if not start.converged:
        return out
    for side in _outwards(speeds_rad_s, start.speed_rad_s):
        last = start
        for w in side:
            tp = _carry(near, problem, last, w, max_speed_step_rad_s, 0)
            out[w] = tp
            if tp.converged:
                last = tp
    return out


def _carry(
    near: Callable[[OrbitProblem, float, TurningPoint], TurningPoint],
    problem: OrbitProblem,
    last: TurningPoint,
    speed: float,
    max_step: float,
    depth: int,
    halve: bool = True,
) -> TurningPoint:
    """``near`` at ``speed`` from ``last`` in steps of at most ``max_step``; a step that fails is
    taken in halves (down to a sixteenth) only with ``halve``."""
    if speed == last.speed_rad_s:
        return last
    if abs(speed - last.speed_rad_s) <= max_step or depth >= 4:
        tp = near(problem, speed, last)
        if tp.converged:
            tp.previous = last
        if tp.converged or depth >= 4 or not halve:
            return tp
    return _halves(near, problem, last, speed, max_step, depth, halve)


def _halves(
    near: Callable[[OrbitProblem, float, TurningPoint], TurningPoint],
    problem: OrbitProblem,
    last: TurningPoint,
    speed: float,
    max_step: float,
    depth: int,
    halve: bool = True,
) -> TurningPoint:
    """:func:`_carry` to ``speed`` through the speed halfway from ``last``."""
    mid = _carry(near, problem, last, last.speed_rad_s + (speed - last.speed_rad_s) / 2, max_step, depth + 1, halve)
    if not mid.converged:
        return failed(last.kind, speed, mid.note, mid.solves)
    return _carry(near, problem, mid, speed, max_step, depth + 1, halve)


def carry(
    problem: OrbitProblem, orbit: Orbit, speed_rad_s: float | None = None, mass_kg: float | None = None, depth: int = 0
) -> Orbit:
    """``orbit`` moved to ``speed_rad_s`` and ``mass_kg`` (default: its own) by Newton's method from
    the tangent predictor, the step taken in halves (up to 16) where it does not converge."""
    w = orbit.speed_rad_s if speed_rad_s is None else float(speed_rad_s)
    m = orbit.mass_kg if mass_kg is None else float(mass_kg)
    o = problem.solve(w, m, tangent_predictor(problem, orbit, w, m))
    if o.converged or depth >= 4:
        return o
    mid = carry(problem, orbit, 0.5 * (orbit.speed_rad_s + w), 0.5 * (orbit.mass_kg + m), depth + 1)
    return carry(problem, mid, w, m, depth + 1) if mid.converged else o


def _fallback(
    problem: OrbitProblem, speed: float, last: TurningPoint | None, rub: Orbit, heavy: Orbit | None
) -> tuple[TurningPoint | None, Orbit | None]:
    """The fold at ``speed`` from the heavy rub there (``heavy``, or ``rub`` carried there from its own speed),
    brought down to just above ``last``'s mass first; and the heavy rub at ``speed`` where it was carried
    there now (None otherwise, or where it did not carry)."""
    carried = None
    if heavy is None:
        o = carry(problem, rub, speed)
        if o.converged and o.in_contact:
            heavy = carried = o
    if heavy is None:
        return None, None
    near = carry(problem, heavy, mass_kg=1.03 * last.mass_kg) if last is not None else heavy
    tp = rub_fold(problem, near if near.converged and near.in_contact else heavy, penetration=last is None)
    return tp, carried


def _portable_fallback(
    problem: OrbitProblem, speed: float, last: TurningPoint | None, rub: Orbit, heavy: Orbit | None
) -> tuple[TurningPoint | None, Orbit | None]:
    """:func:`_fallback` with its orbits detached from the problem, to be sent from another process."""
    tp, carried = _fallback(problem, speed, last, rub, heavy)
    _attach(None, [tp], [carried])
    return tp, carried


def _attach(problem: OrbitProblem | None, points: Iterable[TurningPoint | None], orbits: Iterable[Orbit | None]) -> None:
    """The orbits of ``points`` (and of the points they were carried from) and ``orbits`` attached to
    ``problem``; None detaches them, to be sent from another process."""
    seen: set[int] = set()
    for tp in points:
        while tp is not None and id(tp) not in seen:
            seen.add(id(tp))
            if tp.orbit is not None:
                tp.orbit.problem = problem
            tp = tp.previous
    for o in orbits:
        if o is not None:
            o.problem = problem


def _side(
    problem: OrbitProblem, seed: Orbit, side: list[float], every_speed: bool, on_speed: Callable[[float], None] | None
) -> tuple[dict[float, TurningPoint], dict[float, Orbit]]:
    """:func:`fold_curve`'s first pass over the speeds of one side of the seed, in order outwards."""
    folds: dict[float, TurningPoint] = {}
    heavy: dict[float, Orbit] = {}
    rub, last, fell_back = seed, None, False
    for w in side:
        if every_speed or last is None:
            carried = carry(problem, rub, w)
            if carried.converged and carried.in_contact:
                rub = heavy[w] = carried
        # where the fold does not carry in one step the branch has kinks (a partial rub), and
        # halving the speed step meets them again: the heavy rub brought down in mass goes first,
        # by continuation (the penetration search stalls at those kinks); where that was needed
        # at the last speed it is likely needed here too, and starts on another core at once
        spec = Speculation(_portable_fallback, problem, w, last, rub, heavy.get(w)) if fell_back and can_fork() else None
        tp = _carry(fold_near, problem, last, w, MAX_SPEED_STEP_RAD_S, 0, halve=False) if last is not None else None
        fell_back = tp is None or not tp.converged
        if fell_back:
            if spec is not None:
                found, carried = spec.result()
                _attach(problem, [found], [carried])
            else:
                found, carried = _fallback(problem, w, last, rub, heavy.get(w))
            if carried is not None:
                rub = heavy[w] = carried
            tp = found if found is not None else tp
        elif spec is not None:
            spec.cancel()
        if last is not None and not tp.converged:
            # the whole step has failed above: only its halves are left to try
            tp = _halves(fold_near, problem, last, w, MAX_SPEED_STEP_RAD_S, 0)
        folds[w] = tp if tp is not None else failed("fold", w, "no rub orbit carried to this speed")
        if folds[w].converged:
            last = folds[w]
        if on_speed is not None:
            on_speed(w)
    return folds, heavy


def _portable_side(
    problem: OrbitProblem, seed: Orbit, side: list[float], every_speed: bool
) -> tuple[dict[float, TurningPoint], dict[float, Orbit]]:
    """:func:`_side` with its orbits detached from the problem, to be sent from another process."""
    folds, heavy = _side(problem, seed, side, every_speed, None)
    _attach(None, folds.values(), heavy.values())
    return folds, heavy


def fold_curve(
    problem: OrbitProblem,
    seed: Orbit,
    speeds_rad_s: list[float] | np.ndarray,
    on_speed: Callable[[float], None] | None = None,
    every_speed: bool = True,
) -> tuple[dict[float, TurningPoint], dict[float, Orbit]]:
    """The rub fold at each speed, from the rub orbit ``seed``, and the rub at ``seed``'s mass at each speed.

    Each fold starts from the one at the neighbouring speed (:func:`fold_near`);
    where that fails, from the rub at the seed's mass at that speed (carried
    there from speed to speed: a heavy rub is a full rub, smooth to follow),
    brought down to just above the neighbouring fold's mass. A speed still
    without a fold is tried once more from its neighbours. ``on_speed`` is
    called with each speed once its first search has ended. Without
    ``every_speed`` the rub at the seed's mass is carried only to the speeds
    that need it, from the last one it was carried to.
    """
    w0 = seed.speed_rad_s
    above, below = _outwards(speeds_rad_s, w0)
    if above and below and can_fork():
        # the two sides start from the seed alone: the shorter is carried on another core
        short, other = (above, below) if len(above) <= len(below) else (below, above)
        spec = Speculation(_portable_side, problem, seed, short, every_speed)
        try:
            folds, heavy = _side(problem, seed, other, every_speed, on_speed)
        except BaseException:
            spec.cancel()
            raise
        far_folds, far_heavy = spec.result()
        _attach(problem, far_folds.values(), far_heavy.values())
        folds.update(far_folds)
        heavy.update(far_heavy)
        for w in short if on_speed is not None else ():
            on_speed(w)
    else:
        folds, heavy = {}, {}
        for side in (above, below):
            f, h = _side(problem, seed, side, every_speed, on_speed)
            folds.update(f)
            heavy.update(h)
    # a speed both passes missed is tried again from its found neighbours, the far side first
    grid = sorted(folds)
    for k, w in enumerate(grid):
        if folds[w].converged:
            continue
        for j in (k + 1, k - 1) if w < w0 else (k - 1, k + 1):
            if 0 <= j < len(grid) and folds[grid[j]].converged:
                tp = _carry(fold_near, problem, folds[grid[j]], w, MAX_SPEED_STEP_RAD_S, 0)
                if tp.converged:
                    folds[w] = tp
                    break
    return folds, heavy
