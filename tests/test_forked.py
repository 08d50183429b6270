"""Work done in forked copies of the process, on the other core: the same answers either way."""

from __future__ import annotations

import numpy as np
import pytest

import relev.analysis.orbit_map as orbit_map_module
import relev.model.orbits.curves as curves
import relev.model.orbits.forked as forked
from relev.analysis.orbit_map import orbit_map
from relev.model.orbits.forked import Speculation, forked_map
from relev.model.simulation.assembly import load_models


def _fail(message: str) -> None:
    raise ValueError(message)


def test_a_speculation_gives_its_value_or_raises_its_error():
    assert Speculation(np.arange, 4).result().tolist() == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="bad input"):
        Speculation(_fail, "bad input").result()
    Speculation(sum, [1, 2]).cancel()


def test_without_fork_a_speculation_runs_where_its_result_is_asked(monkeypatch):
    monkeypatch.setattr(forked, "can_fork", lambda: False)
    calls = []
    s = Speculation(calls.append, 1)
    assert calls == []
    s.result()
    assert calls == [1]


def test_a_forked_map_keeps_the_order_counts_progress_and_raises_an_error():
    done = []
    assert forked_map(np.sqrt, [4.0, 9.0, 16.0, 25.0], done.append) == [2.0, 3.0, 4.0, 5.0]
    assert sorted(done) == [1, 2, 3, 4]
    with pytest.raises(ValueError, match="bad item"):
        forked_map(_fail, ["bad item", "bad item"])


@pytest.mark.skipif(not forked.can_fork(), reason="needs the fork start method and two cores")
def test_a_map_worker_keeps_its_own_work_to_itself():
    """A map's workers take the cores: work they start runs in them, not in further copies."""
    assert forked_map(lambda _: forked.can_fork(), [0, 1]) == [False, False]
    assert forked.can_fork()


@pytest.mark.skipif(not forked.can_fork(), reason="needs the fork start method and two cores")
@pytest.mark.parametrize("inside", [False, True])
def test_orbit_map_folds_are_the_same_with_and_without_the_second_core(monkeypatch, inside):
    """Over speeds where the rub is partial (the fold's fallback runs ahead on the second core)
    and where it is full, from the simulated seed at the top speed or from a rub inside the grid
    (its two sides carried at once), the folds, grazing, notes and rub orbits are the same to the
    last bit."""
    sm = load_models()[2]
    speeds, masses = [875.0, 900.0, 925.0, 950.0, 1050.0], [12e-3, 23e-3]
    kw = {"stability": False, "progress": False, "grid_orbits": inside}
    if inside:
        top = orbit_map(sm, speeds, masses, **kw)
        kw["start"] = top.speeds[3].rub_orbits[23e-3]
    two = orbit_map(sm, speeds, masses, **kw)
    assert two.seed["speed_rad_s"] == (950.0 if inside else 1050.0)
    monkeypatch.setattr(forked, "can_fork", lambda: False)
    monkeypatch.setattr(curves, "can_fork", lambda: False)
    alone = orbit_map(sm, speeds, masses, **kw)
    for a, b in zip(two.speeds, alone.speeds):
        assert (a.min_rub_mass_kg, a.grazing_mass_kg, a.notes) == (b.min_rub_mass_kg, b.grazing_mass_kg, b.notes)
        assert a.rub_orbits.keys() == b.rub_orbits.keys()
        assert all(np.array_equal(a.rub_orbits[m].coef, b.rub_orbits[m].coef) for m in a.rub_orbits)
    assert not inside or any(s.rub_orbits for s in two.speeds)
    assert any("continuation" in s.notes for s in alone.speeds), "no speed took the fallback"
    assert all(np.isfinite(s.min_rub_mass_kg) for s in alone.speeds)


@pytest.mark.skipif(not forked.can_fork(), reason="needs the fork start method and two cores")
def test_floquet_multipliers_are_the_same_with_and_without_the_second_core(monkeypatch):
    # fewer Magnus intervals than the map's: the same in both runs, a quarter of the time
    monkeypatch.setattr(orbit_map_module, "FLOQUET_SAMPLES", 64)
    sm = load_models()[2]
    kw = {"progress": False, "seed": (1150.0, 23e-3)}
    two = orbit_map(sm, [1150.0], [20e-3, 23e-3], **kw)
    monkeypatch.setattr(forked, "can_fork", lambda: False)
    alone = orbit_map(sm, [1150.0], [20e-3, 23e-3], **kw)
    a, b = two.speeds[0].rub_orbits, alone.speeds[0].rub_orbits
    assert a.keys() == b.keys() and len(a) == 2
    for m in a:
        assert a[m].stability["max_multiplier"] == b[m].stability["max_multiplier"]
        assert a[m].stability == b[m].stability
