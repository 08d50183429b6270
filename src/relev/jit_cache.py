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

import os
from pathlib import Path

from relev.model.provenance import source_digest

STAMP_NAME = "relev-sources.sha256"
CACHE_SUFFIXES = (".nbi", ".nbc")


def clear_stale(root: Path) -> bool:
    """Remove numba's cache files under ``root``'s ``__pycache__`` directories unless the stamp
    there matches the sources (:func:`relev.model.provenance.source_digest`), then write the stamp; True where the
    stamp was missing or stale. A directory that cannot be written is left as it is: numba then
    caches in its user-wide directory, which this does not reach."""
    stamp = root / "__pycache__" / STAMP_NAME
    digest = source_digest(root)
    try:
        if stamp.exists() and stamp.read_text().strip() == digest:
            return False
        for cache in root.rglob("__pycache__"):
            for p in cache.iterdir():
                if p.suffix in CACHE_SUFFIXES:
                    p.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_name(f"{STAMP_NAME}.{os.getpid()}.tmp")
        tmp.write_text(digest + "\n")
        os.replace(tmp, stamp)
    except OSError:
        return False
    return True
