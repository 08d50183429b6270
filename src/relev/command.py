"""What every subcommand shares: its exceptions and exit codes, the summary on
stdout, the output directory, and the names of the shipped input files.

Light on purpose: :mod:`relev.cli` imports it to build the parser and to
catch the commands' errors, so it imports nothing numerical at module level
and nothing from the command modules (they import it).
"""

from __future__ import annotations

import importlib.util
import itertools
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class CommandFailed(Exception):
    """A run that completed but did not achieve its goal (exit code 1)."""


class BadInput(Exception):
    """A bad argument other than a file's key (a table, a scheduler address): exit code 2."""


def bad_input_errors() -> tuple[type[Exception], ...]:
    """The exceptions that mean a bad input (exit code 2, one message).

    Imported when asked: the readers of time series and trajectories load
    scipy, which ``relev --help`` must not.
    """
    from relev.model.config import ConfigError
    from relev.model.timeseries import TimeSeriesError
    from relev.model.trajectory import TrajectoryError

    return (BadInput, ConfigError, TrajectoryError, TimeSeriesError)


def emit(as_json: bool, summary: Any, text: Callable[[], str] | None = None) -> None:
    """Print the summary as JSON (``as_json``: the only thing on stdout) or as text."""
    if as_json:
        from relev.model.output import to_json

        sys.stdout.write(to_json(summary) + "\n")
    elif text is not None:
        sys.stdout.write(text() + "\n")


def out_dir(path: str | Path, option: str = "--out", create: bool = True) -> Path:
    """The output directory ``path``, created if missing (``create``; else only checked).

    A command calls it once its input files are read and before any work,
    so a path that cannot hold the results (an existing file, a folder
    below a file, one without write permission) is a bad input named after
    ``option`` rather than a failure after minutes of computation. Without
    ``create`` nothing is made: a command that must start a cluster before
    it writes checks first and creates once the cluster is up.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise BadInput(f"{option}: {p} exists and is not a directory")
    if not create:
        # the nearest existing folder must be one that can take the new ones
        base = next((a for a in (p, *p.parents) if a.exists()), Path("."))
        if not base.is_dir():
            raise BadInput(f"{option}: cannot create the directory {p} ({base} is not a directory)")
        if not os.access(base, os.W_OK | os.X_OK):
            raise BadInput(f"{option}: cannot create the directory {p} ({base} is not writable)")
        return p
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(f"{option}: cannot create the directory {p} ({exc.strerror or exc})") from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise BadInput(f"{option}: the directory {p} is not writable")
    return p


def strictly_increasing(option: str, values: Sequence[float]) -> None:
    """Refuse ``values`` of ``option`` unless each is above the one before."""
    if any(b <= a for a, b in itertools.pairwise(values)):
        raise BadInput(f"{option}: must be strictly increasing, got {' '.join(f'{v:g}' for v in values)}")


# --- the shipped input files, by name --------------------------------------

# kind -> (package, data folder): the folders the loaders look in for a bare name
# (relev.analysis.scenario.SCENARIO_DIR, relev.ocp.case.CASE_DIR,
# relev.analysis.sweep.spec.SWEEP_DIR)
DATA_DIRS = {
    "scenario": ("relev.analysis", "scenarios"),
    "case": ("relev.ocp", "cases"),
    "sweep SPEC": ("relev.analysis", "sweep_specs"),
}


def _data_dir(kind: str) -> Path | None:
    # find_spec locates the package without running it (relev.analysis and
    # relev.ocp stay out of sys.modules), installed or editable
    package, folder = DATA_DIRS[kind]
    spec = importlib.util.find_spec(package)
    for loc in (spec.submodule_search_locations or []) if spec else []:
        p = Path(loc) / folder
        if p.is_dir():
            return p
    return None


def available(kind: str) -> list[str]:
    """The names of the shipped input files of ``kind`` (a key of :data:`DATA_DIRS`)."""
    d = _data_dir(kind)
    return sorted(p.stem for p in d.glob("*.toml")) if d else []


def names_help(kind: str) -> str:
    """``'one of a, b, c'`` for a help text."""
    names = available(kind)
    return f"one of {', '.join(names)}" if names else "none shipped"


def is_file_argument(name_or_path: str | Path) -> bool:
    """Whether a name-or-file argument names a file rather than a shipped input."""
    p = Path(name_or_path)
    return p.exists() or p.suffix == ".toml" or len(p.parts) > 1


def check_name(kind: str, name_or_path: str | Path, option: str | None = None) -> None:
    """Refuse a bare name that no shipped input file of ``kind`` has, with one
    message listing those that exist (a file is left to its loader); ``option``
    (``--case``) heads the message."""
    if is_file_argument(name_or_path):
        return
    names = available(kind)
    if str(name_or_path) not in names:
        head = f"{option}: " if option else ""
        raise BadInput(f"{head}no {kind} {str(name_or_path)!r}; available: {', '.join(names)} (or a TOML file)")
