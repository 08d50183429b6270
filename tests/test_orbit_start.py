"""A run started on a harmonic-balance orbit: on it at the start, and staying or leaving as Floquet predicts."""

import numpy as np
import pytest

from relev.analysis.orbit_map import SEED_BLOW, SEED_CHECKPOINTS, SEED_REVOLUTIONS
from relev.analysis.orbit_validation import DEPARTURE_FACTOR, departure, on_orbit_deviation
from relev.model.orbits.balance import OrbitProblem
from relev.model.orbits.floquet import floquet
from relev.model.orbits.seed import SEED_OPTIONS, simulated_orbit
from relev.model.orbits.start import orbit_setup, orbit_state
from relev.model.simulation.assembly import load_models
from relev.model.simulation.state import tdb_offsets_m


@pytest.fixture(scope="module")
def sm():
    return load_models()[2]


@pytest.fixture(scope="module")
def rub23(sm):
    """The synchronous rub at 23 g / 1150 rad/s: torus-unstable."""
    pb = OrbitProblem(sm, harmonics=5)
    o = simulated_orbit(pb, 1150.0, 23e-3, SEED_BLOW, SEED_REVOLUTIONS, SEED_OPTIONS, SEED_CHECKPOINTS)
    assert o.converged and o.in_contact
    return o


@pytest.mark.parametrize("theta_rad", [0.0, 2.0])
def test_the_state_holds_the_orbit_outputs_and_forces(rub23, sm, theta_rad):
    pb = rub23.problem
    ch = pb.channels
    setup = orbit_setup(rub23, 1.0)
    setup.start_s = theta_rad / rub23.speed_rad_s
    st = orbit_state(rub23, setup)
    z = pb.basis.evaluate(rub23.coef, theta_rad)
    y = sm.ymat @ st.q
    na = sm.n_axes
    np.testing.assert_allclose(y[:na], z[ch.x], atol=1e-10)
    np.testing.assert_allclose(tdb_offsets_m(sm, y).ravel(), z[ch.gap], atol=1e-10)
    np.testing.assert_allclose(st.cur, z[ch.i], atol=1e-8)
    force = pb.laws(rub23.speed_rad_s).contact_forces(z[:, None])[:, 0]
    np.testing.assert_allclose(st.lam, force, rtol=1e-6, atol=1e-6)
    assert st.lam.max() > 500.0


def test_the_state_wants_the_orbit_speed(rub23):
    setup = orbit_setup(rub23, 1.0)
    setup.speed = type(setup.speed).constant(1000.0)
    with pytest.raises(ValueError, match="1000 rad/s"):
        orbit_state(rub23, setup)


def test_unstable_rub_leaves_at_its_largest_multiplier(rub23):
    st = floquet(rub23, 128)
    dev, _ = on_orbit_deviation(rub23, 100)
    left, growth = departure(dev)
    # the start lies within the truncated harmonics' mismatch of the orbit (a few um)
    assert dev[0] < 0.02
    assert not st["stable"] and left
    assert abs(growth - st["max_multiplier"]) < 0.03 * st["max_multiplier"]


def test_free_orbit_stays(sm):
    o = OrbitProblem(sm, harmonics=3).solve(1000.0, 12e-3)
    dev, _ = on_orbit_deviation(o, 40)
    assert floquet(o, 64)["stable"]
    assert departure(dev) == (False, pytest.approx(np.nan, nan_ok=True))
    assert dev.max() < 1e-3


def test_departure_growth_of_a_geometric_distance():
    d = 1e-4 * 1.07 ** np.arange(100)
    left, growth = departure(np.minimum(d, 0.8))
    assert left and growth == pytest.approx(1.07, rel=1e-9)
    steady = np.full(50, 1e-4)
    steady[10] = DEPARTURE_FACTOR * 0.9e-4
    assert departure(steady)[0] is False
    stopped = np.concatenate([1e-4 * 1.2 ** np.arange(10), np.full(5, np.inf)])
    assert departure(stopped)[0] is True
    # a start exactly on the orbit is not a departure at the first rounding error
    exact = np.zeros(20)
    exact[5:] = 1e-9
    assert departure(exact)[0] is False
