"""Progress reporting on stderr for long work (simulations, homotopy, sweeps).

On a terminal the bar redraws in place; elsewhere (CI logs, pipes) it prints
a line at every tenth of the way, so logs stay short.

Examples
--------
>>> p = Progress("simulate", total=1.0, enabled=False)
>>> p.update(0.5)
>>> p.close()
"""

from __future__ import annotations

import sys
import threading
import time
from typing import TextIO


class Progress:
    def __init__(self, label: str, total: float, unit: str = "s", enabled: bool = True, stream: TextIO | None = None) -> None:
        self.label = label
        self.total = float(total)
        self.unit = unit
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self._last_draw = 0.0
        self._last_decile = -1
        self.done = 0.0
        self.note = ""

    def update(self, done: float, note: str = "") -> None:
        self.done = float(done)
        self.note = note
        if not self.enabled:
            return
        # nothing to do (a resumed sweep with every point stored) is all done
        frac = min(1.0, self.done / self.total) if self.total > 0 else 1.0
        now = time.perf_counter()
        if self.tty:
            if now - self._last_draw < 0.1 and frac < 1.0:
                return
            self._last_draw = now
            bar = "#" * int(30 * frac)
            self.stream.write(
                f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}% {self.done:.3g}/{self.total:.3g} {self.unit}"
                f"  {now - self.t0:6.1f} s {note}   "
            )
            self.stream.flush()
        else:
            decile = int(10 * frac)
            if decile > self._last_decile:
                self._last_decile = decile
                self.stream.write(
                    f"{self.label}: {100 * frac:3.0f}% ({self.done:.3g}/{self.total:.3g} {self.unit}, "
                    f"{now - self.t0:.1f} s) {note}\n"
                )
                self.stream.flush()

    def close(self, note: str = "") -> None:
        if self.enabled and self.tty:
            self.stream.write(f"\r{self.label}: done in {time.perf_counter() - self.t0:.1f} s {note}".ljust(100) + "\n")
            self.stream.flush()


def log(message: str) -> None:
    """A line of progress text on stderr."""
    sys.stderr.write(message + "\n")
    sys.stderr.flush()


class ticking:  # noqa: N801  (a context manager read as a phrase: ``with ticking("build"):``)
    """A line on stderr every ``every_s`` while a phase without its own
    progress runs (an NLP's construction, say), with the elapsed time.

    >>> with ticking("building", enabled=False):
    ...     pass
    """

    def __init__(self, label: str, every_s: float = 10.0, enabled: bool = True) -> None:
        self.label, self.every_s, self.enabled = label, every_s, enabled
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> ticking:
        if self.enabled:
            t0 = time.perf_counter()

            def tick() -> None:
                while not self._stop.wait(self.every_s):
                    log(f"{self.label}: {time.perf_counter() - t0:.0f} s")

            self._thread = threading.Thread(target=tick, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
