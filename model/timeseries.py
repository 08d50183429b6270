"""Time series with channel names, units and metadata; CSV, MAT and NPZ files.

One format serves every exported series (simulations, optimal trajectories):

* **CSV**: lines starting with ``#`` carry the metadata as ``# key: value``
  (JSON values), then one header row ``name [unit],...``, then data rows;
* **MAT** (MATLAB 5, ``scipy.io.savemat``): one variable per channel (names
  made MATLAB-safe), plus ``units`` and ``metadata`` structs and the cell
  arrays ``channel_names`` (original names) and ``channel_variables``
  (the variable holding each);
* **NPZ**: one array per channel plus ``__units__`` and ``__metadata__``
  (JSON text).

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> ts = TimeSeries({"time_s": np.array([0.0, 1.0]), "x_m": np.array([1e-3, 2e-3])},
...                 {"time_s": "s", "x_m": "m"}, {"case": "demo"})
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> paths = ts.write(d / "demo")
>>> sorted(p.suffix for p in paths)
['.csv', '.mat', '.npz']
>>> back = TimeSeries.read(d / "demo.csv")
>>> back.units["x_m"], float(back.channels["x_m"][1]), back.metadata["case"]
('m', 0.002, 'demo')
"""

from __future__ import annotations

import io
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.io

from relev.model.output import atomic_write, to_json


def matlab_name(name: str) -> str:
    """A MATLAB variable name for a channel: ``+``/``-`` become ``p``/``m``
    (so ``amb_A+45`` and ``amb_A-45`` stay distinct), other symbols ``_``."""
    s = re.sub(r"[^A-Za-z0-9_]", "_", name.replace("+", "p").replace("-", "m"))
    if not s or not s[0].isalpha():
        s = "c_" + s
    return s[:63]


def matlab_names(names: list[str]) -> list[str]:
    out: list[str] = []
    for n in names:
        s = matlab_name(n)
        base, k = s, 1
        while s in out:
            k += 1
            s = f"{base[:58]}_{k}"
        out.append(s)
    return out


INPUTS_FORMAT = "relev-inputs/1"
"""The ``format`` of an input trajectory (:mod:`relev.model.trajectory`)."""
KNOWN_FORMATS = (INPUTS_FORMAT,)
"""The ``format`` metadata values relev reads; a series without one (a
simulation's export, another tool's file) is read as plain channels."""


class TimeSeriesError(ValueError):
    """A time-series file that cannot be read; the message names the file."""


def check_series(series: TimeSeries, where: str) -> None:
    """Refuse a series whose shape or metadata relev cannot use: channels
    that are not 1-D arrays of one length, metadata or units that are not
    tables, an unknown ``format``, a ``time_origin_s`` that is not a finite number."""
    if not isinstance(series.metadata, dict):
        raise TimeSeriesError(f"{where}: the metadata is not a table of keys, got {type(series.metadata).__name__}")
    if not isinstance(series.units, dict) or not all(isinstance(u, str) for u in series.units.values()):
        raise TimeSeriesError(f"{where}: the units are not a table of texts")
    lengths = {n: np.shape(v) for n, v in series.channels.items()}
    for name, shape in lengths.items():
        if len(shape) != 1:
            raise TimeSeriesError(f"{where}: channel {name!r} is not a 1-D series (shape {shape})")
    if len({shape[0] for shape in lengths.values()}) > 1:
        raise TimeSeriesError(f"{where}: the channels differ in length ({', '.join(f'{n} {s[0]}' for n, s in lengths.items())})")
    fmt = series.metadata.get("format")
    if fmt is not None and fmt not in KNOWN_FORMATS:
        raise TimeSeriesError(f"{where}: metadata 'format' is {fmt!r}; relev reads {', '.join(KNOWN_FORMATS)} (or none)")
    if "time_origin_s" in series.metadata:
        t0 = series.metadata["time_origin_s"]
        if isinstance(t0, bool) or not isinstance(t0, (int, float)) or not math.isfinite(t0):
            raise TimeSeriesError(f"{where}: metadata 'time_origin_s' must be a finite number of seconds, got {t0!r}")


@dataclass
class TimeSeries:
    channels: dict[str, np.ndarray]
    units: dict[str, str]
    metadata: dict[str, Any] = field(default_factory=dict)

    def write(self, path_stem: str | Path, formats: tuple[str, ...] = ("csv", "mat", "npz")) -> list[Path]:
        stem = Path(path_stem)
        out = []
        for fmt in formats:
            target = stem.with_suffix(f".{fmt}")
            out.append(atomic_write(target, getattr(self, f"_write_{fmt}")))
        return out

    def _write_csv(self, f: Any) -> None:
        buf = io.StringIO()
        for k, v in self.metadata.items():
            buf.write(f"# {k}: {json.dumps(json.loads(to_json(v)))}\n")
        names = list(self.channels)
        buf.write(",".join(f"{n} [{self.units.get(n, '')}]" for n in names) + "\n")
        data = np.column_stack([np.asarray(self.channels[n], dtype=float) for n in names])
        np.savetxt(buf, data, delimiter=",", fmt="%.10g")
        f.write(buf.getvalue().encode())

    def _write_mat(self, f: Any) -> None:
        names = list(self.channels)
        safe = matlab_names(names)
        md = {matlab_name(k): (v if isinstance(v, str) else to_json(v)) for k, v in self.metadata.items()}
        data: dict[str, Any] = {s: np.asarray(self.channels[n], dtype=float).reshape(-1, 1) for s, n in zip(safe, names)}
        data["units"] = {s: self.units.get(n, "") for s, n in zip(safe, names)}
        data["metadata"] = md
        data["channel_names"] = np.array(names, dtype=object)
        data["channel_variables"] = np.array(safe, dtype=object)
        scipy.io.savemat(f, data, do_compression=True, long_field_names=True)

    def _write_npz(self, f: Any) -> None:
        arrays = {n: np.asarray(v, dtype=float) for n, v in self.channels.items()}
        arrays["__units__"] = np.array(json.dumps(self.units))
        arrays["__metadata__"] = np.array(to_json(self.metadata))
        np.savez_compressed(f, **arrays)

    @classmethod
    def read(cls, path: str | Path) -> TimeSeries:
        """Read a series written by :meth:`write` (or by another tool in that format)."""
        p = Path(path)
        if not p.exists():
            raise TimeSeriesError(f"{p}: file not found")
        if p.is_dir():
            raise TimeSeriesError(f"{p}: is a directory, not a file")
        readers = {".csv": cls._read_csv, ".npz": cls._read_npz, ".mat": cls._read_mat}
        if p.suffix not in readers:
            raise TimeSeriesError(f"{p}: unknown format {p.suffix!r}; use .csv, .mat or .npz")
        try:
            series = readers[p.suffix](p)
        except TimeSeriesError:
            raise
        except Exception as exc:  # a corrupt file of any kind gets one clear message
            raise TimeSeriesError(f"{p}: cannot read ({type(exc).__name__}: {exc})") from None
        check_series(series, str(p))
        return series

    @classmethod
    def _read_csv(cls, p: Path) -> TimeSeries:
        meta: dict[str, Any] = {}
        header = None
        rows = []
        for line in p.read_text().splitlines():
            if line.startswith("#"):
                k, _, v = line[1:].partition(":")
                try:
                    meta[k.strip()] = json.loads(v)
                except json.JSONDecodeError:
                    meta[k.strip()] = v.strip()
            elif header is None:
                header = [h.strip() for h in line.split(",")]
            elif line.strip():
                rows.append(line)
        if header is None:
            raise TimeSeriesError(f"{p}: no header row")
        names, units = [], {}
        for h in header:
            m = re.fullmatch(r"(.+?)\s*\[(.*)\]", h)
            name, unit = (m.group(1), m.group(2)) if m else (h, "")
            names.append(name)
            units[name] = unit
        data = np.loadtxt(io.StringIO("\n".join(rows)), delimiter=",", ndmin=2) if rows else np.zeros((0, len(names)))
        if data.shape[1] != len(names):
            raise TimeSeriesError(f"{p}: {data.shape[1]} columns of data for {len(names)} names")
        return cls({n: data[:, i] for i, n in enumerate(names)}, units, meta)

    @classmethod
    def _read_npz(cls, p: Path) -> TimeSeries:
        with np.load(p, allow_pickle=False) as z:
            units = json.loads(str(z["__units__"])) if "__units__" in z else {}
            meta = json.loads(str(z["__metadata__"])) if "__metadata__" in z else {}
            ch = {k: np.asarray(z[k], dtype=float) for k in z.files if not k.startswith("__")}
        return cls(ch, units, meta)

    @classmethod
    def _read_mat(cls, p: Path) -> TimeSeries:
        d = scipy.io.loadmat(p, squeeze_me=True, simplify_cells=True)
        names = [str(n) for n in np.atleast_1d(d.get("channel_names", []))]
        variables = [str(n) for n in np.atleast_1d(d.get("channel_variables", []))]
        units_s = d.get("units", {}) or {}
        meta_s = d.get("metadata", {}) or {}
        reserved = ("units", "metadata", "channel_names", "channel_variables")
        if not names:
            names = [k for k in d if not k.startswith("__") and k not in reserved]
        if len(variables) != len(names):
            variables = matlab_names(names)
        ch, units = {}, {}
        for n, s in zip(names, variables):
            if s not in d:
                raise TimeSeriesError(f"{p}: channel {n!r} listed but missing")
            ch[n] = np.atleast_1d(np.asarray(d[s], dtype=float)).ravel()
            units[n] = str(units_s.get(s, ""))
        meta = {}
        for k, v in meta_s.items():
            if isinstance(v, np.ndarray) and v.size == 0 and v.dtype.kind == "U":
                v = ""  # how loadmat returns an empty char array
            try:
                meta[k] = json.loads(v) if isinstance(v, str) else v
            except json.JSONDecodeError:
                meta[k] = v
        return cls(ch, units, meta)
