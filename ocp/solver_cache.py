"""A disk cache of built NLP solvers, keyed by the NLP and the solver's options.

Building a FATROP solver of the recovery NLP expands the whole problem and
its derivatives to SX (as does IPOPT's with
:attr:`relev.ocp.solver_options.SolverOptions.ipopt_derivatives` ``expand``); for ``m22g`` that is
about 45 s, several minutes for the larger cases. The built solver is saved
with CasADi's serialisation and loaded again by any later solve of the same
NLP with the same options.

The key is a SHA-256 of the CasADi version, the solver plugin, its options
and the serialised NLP (objective and constraints as functions of the
variables). Bounds and start points are arguments of a solve, not part of
the NLP, so a re-solve from another state or with other bounds hits the
cache, while any change to a case that changes the problem (grid, weights,
model, scaling) misses it. Files are written to a temporary name and then
renamed, so an interrupted save leaves no partial entry; an entry that
fails to load is rebuilt.

The directory is ``$RELEV_CACHE_DIR``, else ``$XDG_CACHE_HOME/relev/solvers``,
else ``~/.cache/relev/solvers``; ``RELEV_CACHE_DIR=off`` turns the cache
off. The oldest entries are removed once the directory holds more than
``$RELEV_CACHE_MAX_GB`` (default 8) GB: an entry of ``m22g``'s FATROP solver
is about 0.7 GB.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections import OrderedDict
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import casadi as ca

CACHE_ENV = "RELEV_CACHE_DIR"
MAX_GB_ENV = "RELEV_CACHE_MAX_GB"
DEFAULT_MAX_GB = 8.0
SUFFIX = ".casadi"
KEPT_SOLVERS = 4
"""How many solvers :func:`cached_nlpsol` keeps in the process with ``keep``."""
_KEPT: OrderedDict[str, ca.Function] = OrderedDict()


def default_cache_dir(environ: Mapping[str, str] | None = None) -> Path | None:
    """The cache directory the environment gives (``None``: the cache is off).

    Parameters
    ----------
    environ
        The environment to read (default: the process's).

    Examples
    --------
    >>> default_cache_dir({"RELEV_CACHE_DIR": "off"}) is None
    True
    >>> default_cache_dir({"XDG_CACHE_HOME": "/var/cache"}).as_posix()
    '/var/cache/relev/solvers'
    """
    env = os.environ if environ is None else environ
    chosen = env.get(CACHE_ENV)
    if chosen is not None:
        return None if chosen.strip().lower() in ("", "off", "0", "none") else Path(chosen).expanduser()
    base = env.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "relev" / "solvers"


def solver_key(nlp: dict, plugin: str, options: dict[str, Any]) -> str:
    """The cache key of a solver: CasADi version, plugin, options and the serialised NLP.

    Parameters
    ----------
    nlp
        ``{"x": ..., "f": ..., "g": ...}`` as given to :func:`casadi.nlpsol`.
    plugin
        ``"fatrop"``, ``"ipopt"``, ...
    options
        The solver's options (JSON-serialisable values).
    """
    digest = hashlib.sha256()
    digest.update(ca.__version__.encode())
    digest.update(plugin.encode())
    digest.update(json.dumps(options, sort_keys=True, default=str).encode())
    problem = ca.Function("nlp", [nlp["x"]], [nlp["f"], nlp["g"]])
    digest.update(problem.serialize().encode())
    return digest.hexdigest()


SOURCE_WORDS = {"disk": "loaded from the cache", "kept": "kept from an earlier solve"}
"""How the logs name where a solver came from (:func:`cached_nlpsol`'s ``source``), when it was not built."""


def cached_nlpsol(
    name: str,
    plugin: str,
    nlp: dict,
    options: dict[str, Any],
    directory: Path | None,
    keep: bool = False,
    functions: Callable[[], dict[str, ca.Function]] | None = None,
) -> tuple[ca.Function, str]:
    """:func:`casadi.nlpsol`, loaded from ``directory`` when built before.

    With ``keep``, the solver is also kept in this process (the last
    :data:`KEPT_SOLVERS` kept), and a later call for the same key returns it
    without a build or a load: a re-plan's solves, one after the other.
    ``functions`` makes options of the solver that are functions of the NLP
    (its derivatives), called only when the solver is built; whether it is
    given is part of the key.

    Returns
    -------
    (solver, source)
        The solver, and where it came from: ``"disk"`` (loaded from
        ``directory``), ``"kept"`` (kept in this process), or ``""`` (built).
    """

    def build() -> dict[str, Any]:
        return {**options, **(functions() if functions else {})}

    if directory is None and not keep:
        return ca.nlpsol(name, plugin, nlp, build()), ""
    key = f"{plugin}-{solver_key(nlp, plugin, {**options, 'functions given': functions is not None})}"
    if keep and key in _KEPT:
        _KEPT.move_to_end(key)
        return _KEPT[key], "kept"
    solver, loaded = _load_or_build(name, plugin, nlp, build, None if directory is None else Path(directory) / f"{key}{SUFFIX}")
    if keep:
        _KEPT[key] = solver
        while len(_KEPT) > KEPT_SOLVERS:
            _KEPT.popitem(last=False)
    return solver, "disk" if loaded else ""


def _load_or_build(
    name: str, plugin: str, nlp: dict, options: Callable[[], dict[str, Any]], path: Path | None
) -> tuple[ca.Function, bool]:
    if path is None:
        return ca.nlpsol(name, plugin, nlp, options()), False
    if path.is_file():
        try:
            solver = ca.Function.load(str(path))
        except RuntimeError:
            path.unlink(missing_ok=True)
        else:
            os.utime(path)
            return solver, True
    solver = ca.nlpsol(name, plugin, nlp, options())
    _save(solver, path)
    return solver, False


def _save(solver: ca.Function, path: Path) -> None:
    """Write ``solver`` to ``path`` through a temporary file; a full disk loses only the entry."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=SUFFIX)
        os.close(fd)
    except OSError:
        return
    try:
        solver.save(tmp)
        os.replace(tmp, path)
    except (OSError, RuntimeError):
        Path(tmp).unlink(missing_ok=True)
        return
    prune(path.parent)


def prune(directory: Path, max_bytes: float | None = None) -> list[Path]:
    """Remove the least recently used entries until ``directory`` holds at most ``max_bytes``.

    ``max_bytes`` defaults to ``$RELEV_CACHE_MAX_GB`` (8 GB); the most recent
    entry is always kept. Returns the removed entries.
    """
    if max_bytes is None:
        try:
            max_bytes = float(os.environ.get(MAX_GB_ENV, DEFAULT_MAX_GB)) * 1e9
        except ValueError:
            max_bytes = DEFAULT_MAX_GB * 1e9
    # temporary files of saves in progress are neither counted nor removed
    entries = [p for p in Path(directory).glob(f"*{SUFFIX}") if not p.name.startswith(".")]
    entries.sort(key=lambda p: p.stat().st_mtime, reverse=True)
    total, removed = 0, []
    for i, p in enumerate(entries):
        total += p.stat().st_size
        # the newest entry stays, even alone over the limit: it is the one just used
        if total > max_bytes and i > 0:
            p.unlink(missing_ok=True)
            removed.append(p)
    return removed
