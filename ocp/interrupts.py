"""Ctrl-C during an NLP's construction or solve: stop at once, with exit code 130.

CasADi's solvers run in compiled code, where Python's own SIGINT handling
does not reach:

* IPOPT (through CasADi) checks Python's pending signals between iterations;
  a handler that raises stops it, but CasADi catches the exception and the
  solve *returns* with status ``NonIpopt_Exception_Thrown`` (or
  ``User_Requested_Stop`` when an iteration callback saw it), with a warning
  on stderr, as if it had failed: the run would go on to its next stage;
* FATROP and the solvers' construction (tens of seconds for the recovery
  NLP) never check: a Ctrl-C would wait until they return.

:class:`interrupt_guard` covers both: its handler records the interrupt and
raises, so IPOPT stops at its next iteration, and the guard raises
:class:`KeyboardInterrupt` as soon as the solver returns (:func:`check`). A
thread woken by the signal itself (``signal.set_wakeup_fd``, written by the
C-level handler even while the main thread is in compiled code) ends the
process with exit code 130 and ``relev: interrupted`` if the compiled call
has not returned :data:`GRACE_S` after the signal. Nothing is written to
disk inside a guard, so ending there leaves nothing half-written.
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import sys
import threading
from types import FrameType, TracebackType

GRACE_S = 2.0
"""How long a compiled call may run on after Ctrl-C before the process ends."""
EXIT_INTERRUPTED = 130
MESSAGE = "relev: interrupted\n"
"""The line ``relev`` prints on an interrupt (as :func:`relev.cli.main` does)."""

_active: interrupt_guard | None = None


class _Muted(io.TextIOBase):
    """``sys.stderr`` inside a guard: passes text through until the interrupt,
    then drops it (CasADi's warning about the exception it caught, a solver's
    last progress line), so the interrupt leaves one line."""

    def __init__(self, stream: io.TextIOBase, guard: interrupt_guard) -> None:
        self.stream, self.guard = stream, guard

    def write(self, text: str) -> int:
        if not self.guard.interrupted:
            self.stream.write(text)
        return len(text)

    def flush(self) -> None:
        self.stream.flush()


class interrupt_guard:  # noqa: N801  (a context manager read as a phrase)
    """Context manager around compiled solver calls: Ctrl-C inside it stops
    the run (:class:`KeyboardInterrupt`, or the process within :data:`GRACE_S`).

    Outside the main thread (a Dask worker's thread) signals cannot be
    handled, and a guard inside another does nothing: both pass through.
    """

    def __init__(self) -> None:
        self.interrupted = False
        self._on = False

    def __enter__(self) -> interrupt_guard:
        global _active
        if _active is not None or threading.current_thread() is not threading.main_thread():
            return self
        self._on = True
        _active = self
        self._done = threading.Event()
        self._read, self._write = os.pipe()
        os.set_blocking(self._write, False)
        self._old_wakeup = signal.set_wakeup_fd(self._write, warn_on_full_buffer=False)
        self._old_handler = signal.signal(signal.SIGINT, self._handler)
        self._stderr = sys.stderr
        sys.stderr = _Muted(sys.stderr, self)
        self._watcher = threading.Thread(target=self._watch, daemon=True)
        self._watcher.start()
        return self

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        self.interrupted = True
        # raising is what stops IPOPT (CasADi checks for a pending exception)
        raise KeyboardInterrupt

    def _watch(self) -> None:
        while True:
            try:
                data = os.read(self._read, 16)
            except OSError:
                return
            if self._done.is_set() or not data:
                return
            if signal.SIGINT in data:
                self.interrupted = True
                if not self._done.wait(GRACE_S):
                    # the compiled call goes on: end the process from here
                    os.write(2, MESSAGE.encode())
                    os._exit(EXIT_INTERRUPTED)
                return

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        global _active
        if not self._on:
            return
        self._done.set()
        with contextlib.suppress(OSError):
            os.write(self._write, b"\0")  # wakes the watcher, which sees the guard done
        signal.signal(signal.SIGINT, self._old_handler)
        signal.set_wakeup_fd(self._old_wakeup)
        sys.stderr = self._stderr
        self._watcher.join(timeout=1.0)
        os.close(self._read)
        os.close(self._write)
        _active = None
        self._on = False
        if self.interrupted and kind is None:
            raise KeyboardInterrupt


def check() -> None:
    """Raise :class:`KeyboardInterrupt` if Ctrl-C came during the current
    guard: the solver that just returned was stopped by it, not by its own
    criteria, and its result must not be taken for a failed stage."""
    if _active is not None and _active.interrupted:
        raise KeyboardInterrupt
