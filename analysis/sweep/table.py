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


class TableError(ValueError):
    """A table that cannot be read as a sweep table; the message names the
    file and the row or column."""


def read_table(path: str | Path, required: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """The rows of a table written by :func:`write_table`, with the columns
    ``required`` present in the header.

    Raises
    ------
    TableError
        For a missing file, a directory, a file that is not UTF-8 CSV text,
        a missing column, or a row with fewer or more cells than the header
        (a table cut short, say): one message naming the file.
    """
    p = Path(path)
    if p.is_dir():
        raise TableError(f"{p}: is a directory, not a table")
    try:
        with p.open(newline="", encoding="utf-8") as f:
            lines = list(csv.reader(f))
    except FileNotFoundError:
        raise TableError(f"{p}: no such table") from None
    except UnicodeDecodeError as exc:
        raise TableError(f"{p}: not a UTF-8 text file (byte {exc.start})") from None
    except csv.Error as exc:
        raise TableError(f"{p}: not a CSV table ({exc})") from None
    except OSError as exc:
        raise TableError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if not lines:
        raise TableError(f"{p}: empty, not a sweep table (no header row)")
    header, body = lines[0], lines[1:]
    missing = [c for c in required if c not in header]
    if missing:
        raise TableError(f"{p}: not a sweep table: missing column(s) {', '.join(missing)}")
    rows = []
    for line_no, cells in enumerate(body, start=2):
        if not cells:
            continue  # a blank line
        if len(cells) != len(header):
            how = "cut short" if len(cells) < len(header) else "too long"
            raise TableError(f"{p}: line {line_no} is {how}: {len(cells)} cells for {len(header)} columns")
        row = {}
        for k, v in zip(header, cells):
            try:
                row[k] = _parse(k, v)
            except ValueError:  # only the integer columns refuse a text
                raise TableError(f"{p}: line {line_no}: column {k!r} is not an integer") from None
        rows.append(row)
    return rows


def meta_path(table: str | Path) -> Path:
    p = Path(table)
    return p.with_name(p.name + ".meta.json")


def write_meta(table: str | Path, meta: dict[str, Any]) -> Path:
    return write_json(meta_path(table), meta)


def read_meta(table: str | Path) -> dict[str, Any] | None:
    """The side file of ``table`` (None without one); an unreadable one is a :class:`TableError`."""
    p = meta_path(table)
    if not p.exists():
        return None
    try:
        meta = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise TableError(f"{p}: cannot read the table's side file ({exc})") from None
    if not isinstance(meta, dict):
        raise TableError(f"{p}: the table's side file is not a JSON object")
    return meta
