"""A computation started on another core before it is known to be needed, and dropped if it is not.

The fold search at one speed tries a cheap start first and a costly
fallback where that fails (:func:`relev.model.orbits.curves.fold_curve`).
Where the cheap start failed at the last speed too, the fallback is likely
needed again: it is then run in a forked copy of the process while the
cheap start is tried, so the two take the time of the longer instead of
their sum. A forked copy computes exactly what this process would (same
code, same state), so the results do not depend on whether it was used.

Without the ``fork`` start method (Windows, or a single core) a
speculation runs its function when its result is asked for, in this
process.

Examples
--------
>>> s = Speculation(sum, [1, 2, 3])
>>> s.result()
6
>>> Speculation(sum, [1]).cancel()
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable
from typing import Any


def can_fork() -> bool:
    """Whether a speculation runs on another core: a ``fork`` start method and more than one core."""
    return "fork" in mp.get_all_start_methods() and (os.cpu_count() or 1) > 1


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
