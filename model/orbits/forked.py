"""Work done in forked copies of this process, on the other cores, with the results it would give here.

A forked copy computes exactly what this process would (same code, same
state), so the results do not depend on whether one was used; only the
values sent back are pickled, never the model.

- :class:`Speculation` starts a computation on another core, and drops it
  if it turns out not to be needed. In
  :func:`relev.model.orbits.curves.fold_curve`:

  - the two sides of the rub seed's speed are independent, and the shorter
    is carried in a copy while this process carries the other;
  - the fold search at one speed tries a cheap start first and a costly
    fallback where that fails; where the cheap start failed at the last
    speed too, the fallback is likely needed again, and runs in a copy
    while the cheap start is tried, so the two take the time of the longer
    instead of their sum.
- :func:`forked_map` maps a function over items on every core: the Floquet
  multipliers of the orbit map's rub orbits (a few seconds each), the
  validation points, the sensitivity study's rigs.

Without the ``fork`` start method (Windows), on a single core, in a
daemonic process or in a worker of a map, both run in this process: a
speculation when its result is asked for.

Examples
--------
>>> s = Speculation(sum, [1, 2, 3])
>>> s.result()
6
>>> Speculation(sum, [1]).cancel()
>>> forked_map(abs, [-1, 2, -3])
[1, 2, 3]
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

_IN_WORKER = False
"""Set in a :func:`forked_map` worker, whose cores are taken: its own work runs in it."""


def can_fork() -> bool:
    """Whether work runs on another core: a ``fork`` start method, more than one core, and
    a process allowed children (a pool's daemonic worker is not, and a :func:`forked_map`
    worker keeps its work to itself)."""
    if _IN_WORKER or mp.current_process().daemon or (os.cpu_count() or 1) < 2:
        return False
    return "fork" in mp.get_all_start_methods()


def _run(conn: Any, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
    try:
        conn.send((True, fn(*args)))
    except BaseException as exc:  # reported to the parent, which raises it where the result is asked for
        conn.send((False, exc))
    finally:
        conn.close()


class Speculation:
    """``fn(*args)`` started in a forked process (see the module docstring); its value must pickle."""

    def __init__(self, fn: Callable[..., Any], *args: Any) -> None:
        self._fn, self._args = fn, args
        self._proc: Any = None
        if can_fork():
            ctx = mp.get_context("fork")
            self._conn, child = ctx.Pipe(duplex=False)
            self._proc = ctx.Process(target=_run, args=(child, fn, args), daemon=True)
            self._proc.start()
            child.close()

    def result(self) -> Any:
        """The function's value (computed here if it was not started elsewhere)."""
        if self._proc is None:
            return self._fn(*self._args)
        try:
            ok, value = self._conn.recv()
        except EOFError:
            # the copy died without an answer (killed, out of memory): compute it here instead
            ok, value = True, self._fn(*self._args)
        finally:
            self._close()
        if not ok:
            raise value
        return value

    def cancel(self) -> None:
        """Drop the computation."""
        if self._proc is not None:
            self._proc.kill()
            self._close()

    def _close(self) -> None:
        self._conn.close()
        self._proc.join()
        self._proc = None


_TASK: tuple[Callable[[Any], Any], Sequence[Any]] | None = None
"""The map in progress, read by the forked workers (which inherit it) so that its items are never pickled."""


def _item(i: int) -> Any:
    global _IN_WORKER
    _IN_WORKER = True
    assert _TASK is not None
    fn, items = _TASK
    return fn(items[i])


def forked_map(
    fn: Callable[[Any], Any], items: Sequence[Any], on_done: Callable[[int], None] | None = None, workers: int | None = None
) -> list[Any]:
    """``[fn(x) for x in items]``, on ``workers`` forked processes (default one per core); ``on_done`` is
    called with the count finished so far after each."""
    global _TASK
    n = min(len(items), (os.cpu_count() or 1) if workers is None else workers)
    if n <= 1 or not can_fork():
        out = []
        for x in items:
            out.append(fn(x))
            if on_done is not None:
                on_done(len(out))
        return out
    results: list[Any] = [None] * len(items)
    _TASK = (fn, items)
    try:
        with ProcessPoolExecutor(n, mp_context=mp.get_context("fork")) as pool:
            futures = {pool.submit(_item, i): i for i in range(len(items))}
            try:
                for done, fut in enumerate(as_completed(futures), 1):
                    results[futures[fut]] = fut.result()
                    if on_done is not None:
                        on_done(done)
            except BaseException:
                # the first error ends the map: the items not started are dropped
                pool.shutdown(wait=True, cancel_futures=True)
                raise
    finally:
        _TASK = None
    return results
