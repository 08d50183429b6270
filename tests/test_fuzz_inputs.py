"""Acceptance: fuzzed variants of the shipped input files never give a
traceback or exit code 1.

Each file-reading command (rig, scenario, case, SPEC, sweep table, input
trajectory) is fed random bytes, truncated files, the file with each
top-level key deleted, and the file with each number set to NaN, -1, 0 and
1e30. Every run must end with exit code 2 and one line on stderr naming the
file, before any work and leaving no output folder, or be accepted: the
commands' heavy entry points raise :class:`Started` here, so an accepted
input never starts a simulation, a solve or a Dask cluster, and the whole
set (about 2000 variants) runs in half a minute.
"""

from __future__ import annotations

import json
import math
import random
import re
import tomllib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from relev.cli import main

ROOT = Path(__file__).resolve().parents[1]
SEED = 20240617
PER_FILE = 400
"""The most variants run per shipped file (a seeded sample beyond it; today every file has fewer)."""
VALUES = (math.nan, -1, 0, 1e30)


class Started(Exception):
    """Raised where a command's work would begin: its inputs were accepted."""


def _started(*args: Any, **kwargs: Any) -> Any:
    raise Started


@pytest.fixture
def no_work(monkeypatch):
    import relev.ocp_commands as oc
    import relev.sim_commands as sc
    import relev.sweep_commands as wc
    from relev.analysis.sweep.atlas import Atlas

    for owner, name in ((sc, "run_scenario"), (oc, "build_rotor"), (wc, "open_client"), (Atlas, "plot")):
        monkeypatch.setattr(owner, name, _started)


# --- writing TOML back (tomllib only reads) -------------------------------------


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"


def _is_tables(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dump_toml(data: dict[str, Any], prefix: str = "") -> str:
    """``data`` as TOML text that :mod:`tomllib` reads back as ``data``."""
    out = [f"{_key(k)} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict) and not _is_tables(v)]
    for k, v in data.items():
        name = f"{prefix}.{_key(k)}" if prefix else _key(k)
        if isinstance(v, dict):
            out += ["", f"[{name}]", dump_toml(v, name)]
        elif _is_tables(v):
            for item in v:
                out += ["", f"[[{name}]]", dump_toml(item, name)]
    return "\n".join(out)


# --- the variants ----------------------------------------------------------------------


def _numbers(node: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """The paths to every number in parsed TOML (list items included)."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _numbers(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _numbers(v, (*path, i))
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield path


def _set(data: Any, path: tuple[Any, ...], value: Any) -> Any:
    data = json.loads(json.dumps(data))  # a deep copy (NaN survives json in Python)
    node = data
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return data


def byte_variants(raw: bytes, rng: random.Random) -> Iterator[tuple[str, bytes]]:
    for k in range(3):
        yield f"random bytes {k}", bytes(rng.randrange(256) for _ in range(rng.randrange(1, 400)))
    for frac in (0.0, 0.1, 0.37, 0.5, 0.81, 0.99):
        yield f"truncated at {frac:.0%}", raw[: int(len(raw) * frac)]


def toml_variants(path: Path, rng: random.Random) -> Iterator[tuple[str, bytes]]:
    raw = path.read_bytes()
    data = tomllib.loads(raw.decode())
    yield from byte_variants(raw, rng)
    for k in data:
        yield f"without [{k}]", dump_toml({x: v for x, v in data.items() if x != k}).encode()
    for p in _numbers(data):
        for v in VALUES:
            yield f"{'.'.join(map(str, p))} = {v}", dump_toml(_set(data, p, v)).encode()


def table_variants(path: Path, rng: random.Random) -> Iterator[tuple[str, bytes]]:
    raw = path.read_bytes()
    yield from byte_variants(raw, rng)
    lines = raw.decode().splitlines()
    header = lines[0].split(",")
    for c in range(len(header)):
        yield (
            f"without column {header[c]}",
            "\n".join(",".join(x for k, x in enumerate(r.split(",")) if k != c) for r in lines).encode(),
        )
    for c, name in enumerate(header):
        for v in VALUES:
            cells = lines[1].split(",")
            cells[c] = repr(v) if isinstance(v, float) else str(v)
            yield f"{name} = {v}", "\n".join([lines[0], ",".join(cells), *lines[2:]]).encode()


def trajectory_variants(path: Path, rng: random.Random) -> Iterator[tuple[str, bytes]]:
    from relev.model.timeseries import TimeSeries

    yield from byte_variants(path.read_bytes(), rng)
    base = TimeSeries.read(path)
    scratch = path.parent / "scratch"

    def written(ts: TimeSeries) -> bytes:
        return ts.write(scratch, ("npz",))[0].read_bytes()

    for name in base.channels:
        yield (
            f"without channel {name}",
            written(TimeSeries({k: v for k, v in base.channels.items() if k != name}, base.units, base.metadata)),
        )
    for key in base.metadata:
        yield (
            f"without metadata {key}",
            written(TimeSeries(base.channels, base.units, {k: v for k, v in base.metadata.items() if k != key})),
        )
    for key, value in base.metadata.items():
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            for v in VALUES:
                yield f"metadata {key} = {v}", written(TimeSeries(base.channels, base.units, {**base.metadata, key: v}))
    for name, data in base.channels.items():
        for v in VALUES:
            changed = data.copy()
            changed[len(changed) // 2] = v
            yield f"{name}[mid] = {v}", written(TimeSeries({**base.channels, name: changed}, base.units, base.metadata))


# --- the inputs and their commands -------------------------------------------------


def _trajectory(tmp: Path) -> Path:
    from relev.model.rig import load_rig
    from relev.model.trajectory import InputTrajectory

    t = np.linspace(0.0, 0.05, 11)
    tdb = np.zeros((11, 4))
    tdb[:, 1] = np.linspace(0.0, 3e-5, 11)
    meta = {"case": "fuzz", "time_origin_s": 1.7}
    return InputTrajectory(t, np.zeros((11, 4)), tdb, meta).write(tmp / "inputs", load_rig(), ("npz",))[0]


def _table(tmp: Path) -> Path:
    from relev.analysis.sweep.spec import load_spec
    from relev.analysis.sweep.table import write_table
    from relev.model.rig import load_rig

    rows = [
        {**pt.columns(), "strategy": s, "disturbance_outcome": "rub", "outcome": o, "peak_contact_force_N": 812.5, "message": ""}
        for pt in load_spec("tiny", load_rig()).points[:4]
        for s, o in (("none", "not-recovered"), ("tdb_together", "recovered"))
    ]
    return write_table(tmp / "table.csv", rows)


def _specs(tmp: Path) -> list[Path]:
    """The shipped SPECs, with the optimal trajectory the atlas SPEC names
    (from the working directory, ``tmp`` here) made for the rig as it is."""
    from relev.model.rig import load_rig
    from relev.model.trajectory import InputTrajectory

    t = np.linspace(0.0, 0.05, 11)
    meta = {"time_origin_s": 1.0, "speed_rad_s": 1170.0, "unbalance_mass_kg": 22e-3, "unbalance_disks": "disk1+disk2+disk3"}
    meta["unbalance_phases_deg"] = [10.0, 0.0, -10.0]
    stem = tmp / "results" / "recovery" / "m22g" / "optimal_inputs"
    InputTrajectory(t, np.zeros((11, 4)), np.zeros((11, 4)), meta).write(stem, load_rig(), ("npz",))
    return sorted((ROOT / "analysis" / "sweep_specs").glob("*.toml"))


INPUTS: dict[str, tuple[Callable[[Path], list[Path]], Callable[[Path, random.Random], Iterator[tuple[str, bytes]]], str]] = {
    "rig": (lambda tmp: [ROOT / "model" / "rigs" / "bath.toml"], toml_variants, ".toml"),
    "scenario": (lambda tmp: sorted((ROOT / "analysis" / "scenarios").glob("*.toml")), toml_variants, ".toml"),
    "case": (lambda tmp: sorted((ROOT / "ocp" / "cases").glob("*.toml")), toml_variants, ".toml"),
    "spec": (_specs, toml_variants, ".toml"),
    "table": (lambda tmp: [_table(tmp)], table_variants, ".csv"),
    "trajectory": (lambda tmp: [_trajectory(tmp)], trajectory_variants, ".npz"),
}


def _argv(kind: str, f: Path, out: Path) -> list[str]:
    return {
        "rig": ["rig", "--rig", str(f)],
        "scenario": ["simulate", str(f)],
        "case": ["recover", "--case", str(f)],
        "spec": ["sweep", str(f)],
        "table": ["atlas", str(f)],
        "trajectory": ["simulate", "fig5", "--inputs", str(f)],
    }[kind] + ["--out", str(out)]


def _run(argv: list[str], capsys) -> tuple[int | str, str]:
    try:
        code: int | str = main(argv)
    except SystemExit as exc:
        code = int(exc.code)
    except Started:
        code = "started"
    return code, capsys.readouterr().err


@pytest.mark.parametrize("kind", list(INPUTS))
def test_fuzzed_inputs_are_refused_cleanly_or_accepted(kind, tmp_path, capsys, no_work, monkeypatch):
    monkeypatch.chdir(tmp_path)  # where a SPEC's relative paths are looked up first
    shipped, variants, suffix = INPUTS[kind]
    rng = random.Random(f"{SEED}-{kind}")
    outcomes: dict[int | str, int] = {}
    for source in shipped(tmp_path):
        # the file as shipped is accepted: the patches stand where work starts
        base_out = tmp_path / "out_base"
        code, err = _run(_argv(kind, source, base_out), capsys)
        assert code in (0, "started"), f"{source} as shipped: {code}\n{err}"
        every = list(variants(source, rng))
        for k, (label, content) in enumerate(rng.sample(every, min(PER_FILE, len(every)))):
            f = tmp_path / f"{source.stem}_{k}{suffix}"
            f.write_bytes(content)
            out = tmp_path / f"out_{source.stem}_{k}"
            try:
                code, err = _run(_argv(kind, f, out), capsys)
            except Exception as exc:  # a traceback: report the variant that gave it
                raise AssertionError(f"{source.name}, {label}: {type(exc).__name__}: {exc}") from exc
            outcomes[code] = outcomes.get(code, 0) + 1
            assert code in (0, 2, "started"), f"{source.name}, {label}: exit {code}\n{err}"
            if code == 2:
                assert err.count("\n") == 1 and str(f) in err, f"{source.name}, {label}: {err!r}"
                assert not out.exists(), f"{source.name}, {label}: refused but left {out}"
            f.unlink()
    assert outcomes.get(2, 0) > 0, outcomes  # the fuzzing reaches the checks
