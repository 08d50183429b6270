"""Shared fixtures: the default rig and its models are built once per session."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from relev.model.config import ConfigError
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.assembly import build_sim_model

# the suite builds its own solvers: a user's solver cache is neither read
# nor filled (tests/test_solver_cache.py gives its own directories); set for
# the subprocesses, and again for each test, whatever one before it changed
os.environ["RELEV_CACHE_DIR"] = "off"


def _file_is_slow(item: pytest.Item) -> bool:
    marks = getattr(getattr(item, "module", None), "pytestmark", [])
    return any(m.name == "slow" for m in (marks if isinstance(marks, list) else [marks]))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Files marked slow as a whole run first: with a file to a process (``--dist loadfile``)
    the longest one taken last leaves the other process idle while it runs."""
    items.sort(key=lambda item: not _file_is_slow(item))


@pytest.fixture(autouse=True)
def _no_solver_cache(monkeypatch):
    monkeypatch.setenv("RELEV_CACHE_DIR", "off")


@pytest.fixture(scope="session")
def rig():
    return load_rig()


@pytest.fixture(scope="session")
def rotor(rig):
    return build_rotor(rig)


@pytest.fixture(scope="session")
def sim_model(rig, rotor):
    return build_sim_model(rig, rotor)


@pytest.fixture
def refused(tmp_path):
    """``refused(good, old, new, load, fragment)``: edit a good input file once,
    load it, and require one ConfigError naming the edited file and ``fragment``."""

    def check(good: Path, old: str, new: str, load, fragment: str) -> None:
        text = Path(good).read_text()
        assert old in text
        p = tmp_path / "bad.toml"
        p.write_text(text.replace(old, new, 1))
        with pytest.raises(ConfigError) as e:
            load(p)
        assert str(e.value).startswith(str(p)) and fragment in str(e.value), str(e.value)

    return check


@pytest.fixture(scope="session")
def rub_setup(rig, rotor, sim_model):
    """Everything the 22 g case's OCP needs from the simulator (:func:`relev.ocp.start.prepare`)."""
    from relev.ocp.case import load_case
    from relev.ocp.start import prepare

    return prepare(load_case("m22g", rig), rig, rotor, sim_model)
