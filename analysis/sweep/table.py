"""The sweep results table: one CSV row per (point, strategy), written atomically.

The whole table is rewritten (temporary file, then rename) after every
finished point, so a killed sweep leaves a complete table of the points
done so far and never a half-written row. A side file ``TABLE.meta.json``
records the SPEC and rig it belongs to, so a restart with another SPEC is
refused instead of mixing two sweeps.

Floats are written with ``repr`` so that a table read back is bit-identical.

Examples
--------
>>> import tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "t.csv"
>>> _ = write_table(p, [{"point_key": "k", "point_index": 0, "strategy": "none", "x": 0.1}])
>>> read_table(p)[0]["x"]
0.1
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

from relev.model.output import atomic_write, write_json

INT_COLUMNS = ("point_index",)
TEXT_COLUMNS = (
    "point_key",
    "disks",
    "phases_deg",
    "disturbance_station",
    "strategy",
    "disturbance_outcome",
    "rub_tdb",
    "outcome",
    "message",
)


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def write_table(path: str | Path, rows: list[dict[str, Any]], strategies: tuple[str, ...] = ()) -> Path:
    """Write ``rows`` sorted by point index and strategy order."""
    order = {s: k for k, s in enumerate(strategies)}
    rows = sorted(rows, key=lambda r: (int(r["point_index"]), order.get(r["strategy"], len(order)), r["strategy"]))
    columns = list(rows[0]) if rows else []
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r[c]) for c in columns])
    data = buf.getvalue().encode()
    return atomic_write(path, lambda f: f.write(data))


def _parse(col: str, text: str) -> Any:
    if col in TEXT_COLUMNS:
        return text
    if col in INT_COLUMNS:
        return int(text)
    try:
        return float(text)
    except ValueError:
        return text


def read_table(path: str | Path) -> list[dict[str, Any]]:
    with Path(path).open(newline="") as f:
        return [{k: _parse(k, v) for k, v in r.items()} for r in csv.DictReader(f)]


def meta_path(table: str | Path) -> Path:
    p = Path(table)
    return p.with_name(p.name + ".meta.json")


def write_meta(table: str | Path, meta: dict[str, Any]) -> Path:
    return write_json(meta_path(table), meta)


def read_meta(table: str | Path) -> dict[str, Any] | None:
    p = meta_path(table)
    return json.loads(p.read_text()) if p.exists() else None
