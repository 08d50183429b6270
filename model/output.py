"""Writing results so that nothing is half-written: temporary file, then rename.

Examples
--------
>>> import tempfile, pathlib, json
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> p = write_json(d / "summary.json", {"a": 1})
>>> json.loads(p.read_text())
{'a': 1}
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import IO, Any

import numpy as np


def package_version() -> str:
    try:
        return metadata.version("relev")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def portable_path(path: str | Path) -> str:
    """``path`` as a result file should record it: relative to the working
    directory when it lies below it, ``relev/...`` inside the installed
    package (a shipped rig, scenario or SPEC), else as given.

    >>> portable_path(Path.cwd() / "results" / "x.json")
    'results/x.json'
    """
    p = Path(path).resolve()
    for root, prefix in ((Path.cwd().resolve(), ""), (Path(__file__).resolve().parents[1], "relev/")):
        if p.is_relative_to(root):
            return prefix + p.relative_to(root).as_posix()
    return str(path)


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Call ``write`` on a temporary file beside ``path``, then rename it into place."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        # mkstemp makes the file private (0600); a result is for everyone to read
        os.chmod(tmp, 0o644)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def to_json(data: Any) -> str:
    """JSON text with numpy values converted and non-finite numbers as null."""
    return json.dumps(_jsonable(data), indent=2, sort_keys=False)


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as JSON (:func:`to_json`) to ``path`` atomically, creating its folder.

    Parameters
    ----------
    path
        The file to write.
    data
        Dicts, lists, numbers, strings, numpy arrays and scalars; NaN and
        infinities are written as ``null``.

    Returns
    -------
    Path
        The file written.
    """
    text = to_json(data) + "\n"
    return atomic_write(path, lambda f: f.write(text.encode()))


def write_text(path: str | Path, text: str) -> Path:
    return atomic_write(path, lambda f: f.write(text.encode()))


def save_figure(fig: Any, path_stem: str | Path, pdf: bool = False) -> list[Path]:
    """Save a matplotlib figure as PNG (and PDF) atomically; close it.

    Parameters
    ----------
    fig
        A ``matplotlib.figure.Figure``.
    path_stem
        The file name without its suffix; the folder is created if missing.
    pdf
        Also write ``<path_stem>.pdf``.

    Returns
    -------
    list of Path
        The files written, the PNG first.
    """
    import matplotlib.pyplot as plt

    stem = Path(path_stem)
    out = []
    for ext in ("png", "pdf") if pdf else ("png",):
        target = stem.with_suffix(f".{ext}")
        out.append(atomic_write(target, lambda f, e=ext: fig.savefig(f, format=e, dpi=130)))
    plt.close(fig)
    return out
