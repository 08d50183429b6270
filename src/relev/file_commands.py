"""``relev convert``: a time series or input trajectory in another container."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from relev.command import emit, out_dir

FORMATS = ("csv", "mat", "npz")


def run_convert(file: str | Path, out: str | Path, *, formats: tuple[str, ...] = FORMATS) -> dict[str, Any]:
    """Write ``file`` (CSV, MAT or NPZ, as relev writes them) as ``formats`` under
    ``out``, with the same stem, channels, units and metadata."""
    from relev.model.timeseries import TimeSeries

    src = Path(file)
    series = TimeSeries.read(src)
    written = series.write(out_dir(out) / src.stem, tuple(f for f in formats if f != src.suffix.lstrip(".")))
    return {"file": str(src), "channels": len(series.channels), "written": [str(p) for p in written]}


def cmd_convert(args: argparse.Namespace) -> dict[str, Any]:
    s = run_convert(args.file, args.out, formats=tuple(args.to))
    emit(args.json, s, lambda: "wrote " + ", ".join(s["written"]))
    return s
