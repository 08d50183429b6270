"""What code a stored result was computed with: a digest of relev's own sources.

A result kept on disk and reused later (numba's compiled code, a sweep table
that a run resumes) is only valid for the sources that made it. Their
SHA-256 is cheap to take (the packages are small) and changes with any
edit, so a reuse can check it first.

Examples
--------
>>> d = package_digest("relev.model", "relev.analysis")
>>> len(d), d == package_digest("relev.model", "relev.analysis"), d == package_digest("relev.model")
(16, True, False)
"""

from __future__ import annotations

import hashlib
import importlib.util
from pathlib import Path


def source_digest(root: Path) -> str:
    """SHA-256 (hex) over the relative paths and contents of every ``.py`` file under ``root``."""
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(p.read_bytes())
    return h.hexdigest()


def package_dir(package: str) -> Path:
    """The directory of an installed package (``"relev.model"``, ``"relev.analysis"``)."""
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError(f"no package {package!r}")
    return Path(next(iter(spec.submodule_search_locations)))


def package_digest(*packages: str) -> str:
    """The first 16 hex digits of the SHA-256 over the sources of ``packages``, in order."""
    h = hashlib.sha256()
    for name in packages:
        h.update(name.encode() + b"\0" + source_digest(package_dir(name)).encode())
    return h.hexdigest()[:16]
