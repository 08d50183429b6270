"""Live progress of an NLP solve: iteration, objective and infeasibility on stderr.

IPOPT and FATROP both print an iteration table (``iter objective inf_pr
inf_du ...``) on the process's standard output; FATROP's CasADi interface
calls no iteration callback. :class:`IterationWatch` therefore reads that
table: while a solve runs, ``sys.stdout`` and file descriptor 1 are a pipe
read by a thread, the C library's buffers are flushed every second, and a line goes to stderr
whenever ``every_s`` has passed (and at the first iteration). Standard
output is restored when the solve ends, so a ``--json`` summary printed
afterwards is the only thing there.

Examples
--------
>>> parse_iteration("  12  3.4500000e+02 1.20e-03 4.00e-01  -2.5 1.0e-01    -  1.0e+00 1.0e+00f  1")
(12, 345.0, 0.0012, 0.4)
>>> parse_iteration("iter    objective    inf_pr   inf_du lg(mu)") is None
True
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import sys
import threading
import time
from types import TracebackType

from relev.model.progress import log

# "  12  3.45e+02 1.20e-03 4.00e-01 ..." (IPOPT marks restoration iterations "12r")
_ROW = re.compile(r"^\s*(\d+)r?\s+([-+]?[\d.]+(?:[eE][-+]?\d+)?)\s+([\d.]+(?:[eE][-+]?\d+)?)\s+([\d.]+(?:[eE][-+]?\d+)?)\s")
SOLVER_PRINT_LEVEL = 5
"""The print level at which both solvers print their iteration table."""


def parse_iteration(line: str) -> tuple[int, float, float, float] | None:
    """(iteration, objective, primal infeasibility, dual infeasibility) of a table row, else None."""
    m = _ROW.match(line)
    if m is None:
        return None
    return int(m.group(1)), float(m.group(2)), float(m.group(3)), float(m.group(4))


def is_regularised(line: str) -> bool:
    """Whether a table row's ``lg(rg)`` column (the seventh, in IPOPT's and FATROP's tables) holds a value.

    >>> is_regularised("  5  1.9e+00 7.36e+00 9.62e+01  -1.0 5.15e+01    0.0  6.44e-01   1.54e-01h  1")
    True
    >>> is_regularised("  4  2.0e+00 8.71e+00 2.31e+01  -1.0 2.06e+01      -  3.00e-01   7.22e-01f  1")
    False
    """
    fields = line.split()
    return len(fields) > 6 and fields[6] != "-"


def _flush_c_stdio() -> None:
    # the solvers print through the C library, whose buffer on a pipe holds dozens of rows
    with contextlib.suppress(OSError, AttributeError):  # no C library to flush (not POSIX)
        ctypes.CDLL(None).fflush(None)


class IterationWatch:
    """Context manager: the solver's iteration table read during a solve,
    one progress line on stderr per ``every_s`` with the elapsed time."""

    def __init__(self, label: str, every_s: float = 10.0, enabled: bool = True, report: bool = True) -> None:
        self.label = label
        self.every_s = every_s
        self.enabled = enabled
        self.report = report
        """Write the progress lines (``False``: read the table only, for :meth:`idle_s`)."""
        self.last: tuple[int, float, float, float] | None = None
        self.iterations = 0
        self.regularised = 0
        """Table rows whose ``lg(rg)`` column shows a regularised KKT matrix (one or more extra factorisations)."""
        self._done = threading.Event()
        self._lock = threading.Lock()
        self._threads: list[threading.Thread] = []

    def __enter__(self) -> IterationWatch:
        if not self.enabled:
            return self
        self._t0 = time.perf_counter()
        self._row_s = self._t0
        self._reported_s = -float("inf")
        sys.stdout.flush()
        _flush_c_stdio()
        self._saved = os.dup(1)
        read_fd, write_fd = os.pipe()
        os.dup2(write_fd, 1)
        # CasADi prints its solvers' output through Python's sys.stdout, the
        # solvers' C code through file descriptor 1: both go to the pipe
        self._saved_stdout = sys.stdout
        sys.stdout = os.fdopen(write_fd, "w", buffering=1)
        self._threads = [
            threading.Thread(target=self._read, args=(read_fd,), daemon=True),
            threading.Thread(target=self._tick, daemon=True),
        ]
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if not self.enabled:
            return
        _flush_c_stdio()
        sys.stdout.close()
        sys.stdout = self._saved_stdout
        os.dup2(self._saved, 1)  # closes the pipe's last write end: the reader sees its end
        os.close(self._saved)
        self._done.set()
        for t in self._threads:
            t.join(timeout=5.0)

    def _read(self, fd: int) -> None:
        with os.fdopen(fd, "r", errors="replace") as pipe:
            for line in pipe:
                row = parse_iteration(line)
                if row is not None:
                    self._row_s = time.perf_counter()
                    self.last = row
                    self.iterations = row[0]
                    self.regularised += is_regularised(line)
                    self._report(first=row[0] == 0)

    def _tick(self) -> None:
        while not self._done.wait(1.0):
            _flush_c_stdio()
            self._report()

    def idle_s(self) -> float:
        """Seconds since the table's last row (or since the solve began); 0 when not reading."""
        return time.perf_counter() - self._row_s if self.enabled else 0.0

    def _report(self, first: bool = False) -> None:
        now = time.perf_counter() - self._t0
        with self._lock:
            if not self.report or self.last is None or not (first or now - self._reported_s >= self.every_s):
                return
            self._reported_s = now
            it, obj, inf_pr, inf_du = self.last
        log(f"{self.label}: iteration {it}, objective {obj:.6g}, infeasibility {inf_pr:.2e} (dual {inf_du:.2e}), {now:.0f} s")
