"""The parser's parts: checked option values (``type=`` functions of
:mod:`argparse`), the one-line error and the help format.

A bad number on the command line (NaN, an infinity, a negative or zero step,
a fractional count) is refused by the parser itself, so the message names the
option and nothing runs. Light on purpose: :mod:`relev.cli` imports it to
build the parser, and ``relev --help`` must load nothing numerical.

Examples
--------
>>> positive_float("2e-5")
2e-05
>>> positive_float("nan")
Traceback (most recent call last):
...
argparse.ArgumentTypeError: must be a positive number, got 'nan'
>>> nonnegative_int("3")
3
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any, NoReturn

from relev.command import EXIT_BAD_INPUT


def finite_float(text: str) -> float:
    """A finite number (no NaN, no infinity)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return v


def _finite_where(text: str, ok: Callable[[float], bool], what: str) -> float:
    """A finite number for which ``ok`` holds; else an error saying it ``must be`` ``what``."""
    try:
        v = finite_float(text)
    except argparse.ArgumentTypeError:
        v = math.nan
    if math.isnan(v) or not ok(v):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return v


def positive_float(text: str) -> float:
    """A finite number above zero (a step, a duration, a speed limit)."""
    return _finite_where(text, lambda v: v > 0.0, "a positive number")


def nonnegative_float(text: str) -> float:
    """A finite number at or above zero."""
    return _finite_where(text, lambda v: v >= 0.0, "a number at or above 0")


def _integer(text: str, minimum: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer of at least {minimum}, got {text!r}") from None
    if v < minimum:
        raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {text!r}")
    return v


def positive_int(text: str) -> int:
    """An integer of at least 1 (a count of samples, runs or workers)."""
    return _integer(text, 1)


def nonnegative_int(text: str) -> int:
    """An integer of at least 0 (a seed, a number of re-planned samples)."""
    return _integer(text, 0)


class Parser(argparse.ArgumentParser):
    """The parser of ``relev`` and its subcommands: a bad option gives one
    line (``relev simulate: error: argument --step: ...``) and exit code 2,
    without the usage block, like a bad input file."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default: numbers lists space-separated,
    flags as ``off``. An option whose help already states its default (``(default``)
    or whose default is None (the help says what None means) is left as written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if not action.option_strings or "(default" in text or d is None or d is argparse.SUPPRESS:
            return text
        if action.nargs == 0:
            return f"{text} (default: {'on' if d else 'off'})"
        shown = " ".join(_shown(x) for x in d) if isinstance(d, (list, tuple)) else _shown(d)
        return f"{text} (default: {shown.replace('%', '%%')})"


def _shown(x: Any) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)
