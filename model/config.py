"""Reading and checking TOML input files: rigs, scenarios, OCP cases, specs.

Every input file of relev goes through :func:`read_toml` and a
:class:`Table` view, so that a bad file always fails the same way: one
:class:`ConfigError` that names the file and the dotted key.

Examples
--------
>>> t = Table({"clearance_m": 4e-4}, "rig.toml", "tdb")
>>> t.positive("clearance_m")
0.0004
>>> t.finish()
>>> Table({"x": 1.0}, "rig.toml", "tdb").finish()
Traceback (most recent call last):
...
relev.model.config.ConfigError: rig.toml: tdb.x: unknown key
>>> Table({"clearance_mm": 0.4}, "rig.toml", "tdb").positive("clearance_m")
Traceback (most recent call last):
...
relev.model.config.ConfigError: rig.toml: tdb.clearance_mm: unknown key; did you mean clearance_m?
"""

from __future__ import annotations

import difflib
import tomllib
from pathlib import Path
from typing import Any


class ConfigError(ValueError):
    """A bad input file. ``str()`` gives ``FILE: KEY: problem``."""

    def __init__(self, path: str | Path, key: str, problem: str) -> None:
        self.path = str(path)
        self.key = key
        self.problem = problem
        super().__init__(f"{self.path}: {key}: {problem}" if key else f"{self.path}: {problem}")

    def __reduce__(self) -> tuple[type[ConfigError], tuple[str, str, str]]:
        # rebuilt from its three parts: the default pickling passes the message
        # alone, and a worker's error could then not be unpickled in the parent
        return (type(self), (self.path, self.key, self.problem))


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, turning I/O, encoding and syntax errors into ConfigError.

    A file that is not UTF-8 text (a binary file, another encoding) is
    refused with the offset of its first bad byte: TOML is UTF-8 by definition.
    """
    p = Path(path)
    try:
        with p.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(p, "", "file not found") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(p, "", f"not a UTF-8 text file (byte {exc.start} is 0x{exc.object[exc.start]:02x})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(p, "", f"not valid TOML ({exc})") from None
    except OSError as exc:
        raise ConfigError(p, "", f"cannot read ({exc.strerror})") from None


class Table:
    """A checked view of one TOML table.

    Each accessor marks its key as used; :meth:`finish` then refuses any key
    that nobody asked for, so a misspelt key is an error, not a silent
    default.
    """

    def __init__(self, data: Any, path: str | Path, prefix: str = "") -> None:
        if not isinstance(data, dict):
            raise ConfigError(path, prefix, "expected a table")
        self.data = data
        self.path = str(path)
        self.prefix = prefix
        self._used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, problem: str) -> ConfigError:
        return ConfigError(self.path, self.key(name), problem)

    def has(self, name: str) -> bool:
        return name in self.data

    def _get(self, name: str, default: Any) -> Any:
        self._used.add(name)
        if name not in self.data:
            if default is _REQUIRED:
                # a required key spelt wrongly (clearance_mm for clearance_m) is
                # the other key's mistake: name that one, with the suggestion
                close = _misspelt(name, [k for k in self.data if k not in self._used])
                if close:
                    raise self.error(close, f"unknown key; did you mean {name}?")
                raise self.error(name, "missing key")
            return default
        return self.data[name]

    def number(self, name: str, default: Any = None) -> float:
        if name not in self.data and default is not None:
            self._used.add(name)
            return float(default)
        v = self._get(name, _REQUIRED if default is None else default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(name, f"expected a number, got {v!r}")
        if not _finite(v):
            raise self.error(name, f"must be finite, got {v!r}")
        return float(v)

    def positive(self, name: str, default: Any = None) -> float:
        if name not in self.data and default is not None:
            return self.number(name, default)
        v = self.number(name, default)
        if v <= 0.0:
            raise self.error(name, f"must be positive, got {v!r}")
        return v

    def nonnegative(self, name: str, default: Any = None) -> float:
        v = self.number(name, default)
        if v < 0.0:
            raise self.error(name, f"must not be negative, got {v!r}")
        return v

    def in_range(self, name: str, lo: float, hi: float, default: Any = None) -> float:
        v = self.number(name, default)
        if not lo <= v <= hi:
            raise self.error(name, f"must lie in [{lo:g}, {hi:g}], got {v!r}")
        return v

    def integer(self, name: str, default: Any = None, minimum: int | None = None) -> int:
        v = self._get(name, _REQUIRED if default is None else default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(name, f"expected an integer, got {v!r}")
        if minimum is not None and v < minimum:
            raise self.error(name, f"must be at least {minimum}, got {v!r}")
        return v

    def string(self, name: str, default: Any = None, choices: tuple[str, ...] | None = None) -> str:
        v = self._get(name, _REQUIRED if default is None else default)
        if not isinstance(v, str):
            raise self.error(name, f"expected a string, got {v!r}")
        if choices is not None and v not in choices:
            raise self.error(name, f"must be one of {', '.join(choices)}; got {v!r}")
        return v

    def boolean(self, name: str, default: Any = None) -> bool:
        v = self._get(name, _REQUIRED if default is None else default)
        if not isinstance(v, bool):
            raise self.error(name, f"expected true or false, got {v!r}")
        return v

    def numbers(self, name: str, default: Any = None, length: int | None = None) -> list[float]:
        v = self._get(name, _REQUIRED if default is None else default)
        if not isinstance(v, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            raise self.error(name, f"expected a list of numbers, got {v!r}")
        if length is not None and len(v) != length:
            raise self.error(name, f"expected {length} numbers, got {len(v)}")
        if not all(_finite(x) for x in v):
            raise self.error(name, "numbers must be finite")
        return [float(x) for x in v]

    def strings(self, name: str, default: Any = None) -> list[str]:
        v = self._get(name, _REQUIRED if default is None else default)
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise self.error(name, f"expected a list of strings, got {v!r}")
        return list(v)

    def table(self, name: str, optional: bool = False) -> Table:
        v = self._get(name, {} if optional else _REQUIRED)
        return Table(v, self.path, self.key(name))

    def tables(self, name: str, optional: bool = False) -> list[Table]:
        v = self._get(name, [] if optional else _REQUIRED)
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
            raise self.error(name, "expected an array of tables ([[...]])")
        return [Table(x, self.path, f"{self.key(name)}[{i}]") for i, x in enumerate(v)]

    def raw(self, name: str, default: Any = None) -> Any:
        return self._get(name, _REQUIRED if default is None else default)

    def finish(self) -> None:
        """Refuse keys that were never read, suggesting the closest key that
        was asked for but not given (a misspelt name or unit suffix)."""
        expected = [k for k in self._used if k not in self.data]
        for k in self.data:
            if k not in self._used:
                close = difflib.get_close_matches(k, expected, n=1)
                raise self.error(k, f"unknown key; did you mean {close[0]}?" if close else "unknown key")


def _misspelt(name: str, unread: list[str]) -> str | None:
    """The key of ``unread`` that is most likely ``name`` misspelt, if any.

    The keys not read yet include keys read later, so a likeness alone
    (``disturbance`` for ``unbalance``) is not enough: the key must be very
    close, or begin with the same word and differ in the rest (a unit
    suffix: ``clearance_mm``, ``mass_g`` for ``mass_kg``)."""
    for k in difflib.get_close_matches(name, unread, n=3, cutoff=0.6):
        if k.split("_")[0] == name.split("_")[0] or difflib.SequenceMatcher(None, k, name).ratio() >= 0.8:
            return k
    return None


_REQUIRED = object()
_FLOAT_MAX_INT = int(1.7976931348623157e308)


def _finite(v: float) -> bool:
    """Whether a TOML number is finite as a float: not NaN nor infinite, and
    no integer beyond the float range (``float()`` would raise on it)."""
    return abs(v) <= _FLOAT_MAX_INT  # False for NaN as well
