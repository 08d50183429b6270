"""Numba's on-disk cache of relev's compiled functions, cleared when any of their sources changes.

Numba keys a cached function on the source of its own file only: a function
that calls, or inlines, compiled functions of other files (the simulator's
time step calls the force laws, the contact law and the banded solves) keeps
its cached machine code when those files change. After an upgrade in place,
or any edit of the called files, a run would then use the old physics
without a word. :func:`clear_stale` keeps, beside the cache, the SHA-256 of
every source file of the package it compiles from, and removes the cached
code when that changes; the next run compiles again (about a minute) and
the cache is valid from then on.

Examples
--------
>>> import tempfile
>>> from pathlib import Path
>>> root = Path(tempfile.mkdtemp())
>>> _ = (root / "law.py").write_text("K = 1.0\\n")
>>> (root / "__pycache__").mkdir()
>>> _ = (root / "__pycache__" / "law.step-3.py311.nbi").write_bytes(b"")
>>> clear_stale(root), clear_stale(root)
(True, False)
>>> _ = (root / "law.py").write_text("K = 2.0\\n")
>>> _ = (root / "__pycache__" / "law.step-3.py311.nbi").write_bytes(b"")
>>> clear_stale(root), sorted(p.name for p in (root / "__pycache__").iterdir())
(True, ['relev-sources.sha256'])
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

from relev.model.provenance import source_digest

STAMP_NAME = "relev-sources.sha256"
CACHE_SUFFIXES = (".nbi", ".nbc")


def clear_stale(root: Path) -> bool:
    """Remove numba's cache files of ``root``'s sources unless the stamp beside them matches
    the sources (:func:`relev.model.provenance.source_digest`), then write the stamp; True where a
    stamp was missing or stale.

    The cache files are looked for where numba writes them: in the ``__pycache__``
    directories under ``root`` (one stamp, in ``root``'s), and, for the directories whose
    sources numba has cached there, under ``NUMBA_CACHE_DIR`` and numba's user-wide cache
    directory (its choice when ``__pycache__`` cannot be written; a stamp in each). A
    location that cannot be written is left as it is."""
    digest = source_digest(root)
    cleared = False
    for stamp, caches in _cache_sets(root):
        cleared |= _refresh(stamp, caches, digest)
    return cleared


def _refresh(stamp: Path, caches: list[Path], digest: str) -> bool:
    try:
        if stamp.exists() and stamp.read_text().strip() == digest:
            return False
        for cache in caches:
            if cache.is_dir():
                for p in cache.iterdir():
                    if p.suffix in CACHE_SUFFIXES:
                        p.unlink(missing_ok=True)
        stamp.parent.mkdir(parents=True, exist_ok=True)
        tmp = stamp.with_name(f"{STAMP_NAME}.{os.getpid()}.tmp")
        tmp.write_text(digest + "\n")
        os.replace(tmp, stamp)
    except OSError:
        return False
    return True


def _cache_sets(root: Path) -> list[tuple[Path, list[Path]]]:
    """(stamp, cache directories) for each place numba may keep the compiled code of ``root``'s sources."""
    dirs = sorted({p.parent for p in root.rglob("*.py") if "__pycache__" not in p.parts} | {root})
    sets = [(root / "__pycache__" / STAMP_NAME, [d / "__pycache__" for d in dirs])]
    for base in _numba_bases():
        caches = [base / _numba_subpath(d) for d in dirs]
        if any(c.is_dir() for c in caches):
            sets.append((base / _numba_subpath(root) / STAMP_NAME, caches))
    return sets


def _numba_bases() -> list[Path]:
    """``NUMBA_CACHE_DIR`` and numba's user-wide cache directory, those that exist. numba is
    imported only where one of them may (``import relev`` does not load it otherwise)."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    wide = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"
    if user or wide.is_dir() or sys.platform != "linux":
        try:
            from numba.misc.appdirs import AppDirs

            wide = Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)
        except ImportError:  # numba's internals moved: the Linux rule above
            pass
    return [b for b in ([Path(user)] if user else []) + [wide] if b.is_dir()]


def _numba_subpath(directory: Path) -> str:
    """The directory numba keeps the cache of ``directory``'s sources in, relative to a cache base."""
    try:
        from numba.core.caching import _CacheLocator

        return _CacheLocator.get_suitable_cache_subpath(str(directory / "module.py"))
    except ImportError:  # numba's rule as of 0.6x: the directory's name and the SHA-1 of its path
        path = os.path.abspath(directory)
        return f"{os.path.basename(path)}_{hashlib.sha1(path.encode()).hexdigest()}"
