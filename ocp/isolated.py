"""A solver call in a child process, stopped when it stalls or runs out of time.

FATROP checks neither a clock nor Python's signals, and from some starts one
of its iterations never ends: from its own initial guess, the 24 g case's
first stage sat at iteration 149 with a dual infeasibility of 3e18 for as
long as it was left. :func:`call` therefore runs the solver in a forked copy
of the process (the built solver is shared, copy-on-write) and waits for it;
the parent stops the copy when ``stop()`` gives a reason or ``max_wall_s``
has passed, and the caller goes on as after a failed stage. The copy's solver
output goes where the parent's goes (an :class:`relev.ocp.solver_progress.IterationWatch`
reads it), and it dies with the parent and on Ctrl-C.

Where ``os.fork`` is missing the call runs in the process itself, with no limit.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

STALLED = "Stalled"
"""The status of a call stopped because it made no progress."""
DIVERGED = "Diverged"
"""The status of a call stopped because its iterates ran away."""
OUT_OF_TIME = "Maximum_Wall_Time_Exceeded"
"""The status of a call stopped at its wall-time limit (IPOPT's word for it)."""
_PR_SET_PDEATHSIG = 1


def call(
    solver: ca.Function,
    args: dict[str, Any],
    stop: Callable[[], str | None] | None = None,
    max_wall_s: float | None = None,
    poll_s: float = 0.2,
) -> tuple[dict[str, np.ndarray] | None, dict[str, Any]]:
    """``solver(**args)`` and ``solver.stats()``, run in a child process.

    Parameters
    ----------
    solver
        A built :func:`casadi.nlpsol`.
    args
        Its arguments (``x0``, bounds, multipliers).
    stop
        Polled every ``poll_s`` while the child runs; a status (such as
        :data:`STALLED`) stops it and is returned as ``return_status``.
    max_wall_s
        Stop the child after this long (``None``: no limit).

    Returns
    -------
    (result, stats)
        The solver's outputs as arrays, or ``None`` when the call was stopped
        (``stats["return_status"]`` then says why); its statistics.
    """
    if not hasattr(os, "fork"):
        res = solver(**args)
        return {k: np.asarray(v) for k, v in res.items()}, dict(solver.stats())
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: solve, hand the result over, and end without Python's clean-up
        status = 1
        try:
            os.close(read_fd)
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            with contextlib.suppress(OSError, AttributeError):  # only Linux ends a child with its parent
                ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
            res = solver(**args)
            payload = pickle.dumps(({k: np.asarray(v) for k, v in res.items()}, _plain(solver.stats())))
            with os.fdopen(write_fd, "wb") as pipe:
                pipe.write(payload)
            status = 0
        finally:
            with contextlib.suppress(Exception):
                sys.stdout.flush()
                ctypes.CDLL(None).fflush(None)
            os._exit(status)
    os.close(write_fd)
    chunks: list[bytes] = []
    reader = threading.Thread(target=_read_all, args=(read_fd, chunks), daemon=True)
    reader.start()
    t0 = time.perf_counter()
    stopped = ""
    try:
        while reader.is_alive():
            reader.join(poll_s)
            if not reader.is_alive():
                break
            if max_wall_s is not None and time.perf_counter() - t0 > max_wall_s:
                stopped = OUT_OF_TIME
            elif stop is not None:
                stopped = stop() or ""
            if stopped:
                os.kill(pid, signal.SIGKILL)
                break
    finally:
        # also on Ctrl-C in the parent: the child never outlives the call
        with contextlib.suppress(ProcessLookupError):
            if reader.is_alive():
                os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        reader.join(5.0)
    if stopped or not chunks:
        return None, {"return_status": stopped or "Child_Process_Died", "success": False, "iter_count": 0}
    result, stats = pickle.loads(b"".join(chunks))
    return result, stats


def _read_all(fd: int, chunks: list[bytes]) -> None:
    with os.fdopen(fd, "rb") as pipe:
        while data := pipe.read(1 << 20):
            chunks.append(data)


def _plain(stats: dict[str, Any]) -> dict[str, Any]:
    """The statistics that pickle as plain values (numbers, strings, flags)."""
    return {k: v for k, v in stats.items() if isinstance(v, (bool, int, float, str))}
