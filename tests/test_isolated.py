"""A solver call in a child process: the same answer, and stopped when it stalls or runs out of time."""

from __future__ import annotations

import time

import casadi as ca
import numpy as np
import pytest

from relev.ocp import isolated


@pytest.fixture(scope="module")
def rosenbrock() -> ca.Function:
    x = ca.MX.sym("x", 2)
    nlp = {"x": x, "f": (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2, "g": x[0] + x[1]}
    return ca.nlpsol("s", "ipopt", nlp, {"print_time": 0, "ipopt.print_level": 0, "ipopt.sb": "yes"})


ARGS = {"x0": [-1.2, 1.0], "lbg": -10.0, "ubg": 10.0}


def test_the_child_gives_the_solvers_own_answer_bit_for_bit(rosenbrock):
    res, stats = isolated.call(rosenbrock, ARGS)
    direct = rosenbrock(**ARGS)
    assert np.array_equal(res["x"], np.asarray(direct["x"]))
    assert np.array_equal(res["lam_g"], np.asarray(direct["lam_g"]))
    assert stats["return_status"] == "Solve_Succeeded"
    assert stats["iter_count"] == rosenbrock.stats()["iter_count"] > 5


class _Slow(ca.Callback):
    """``x^2``, a second per evaluation: a solve that takes far longer than the limits below."""

    def __init__(self) -> None:
        ca.Callback.__init__(self)
        self.construct("slow", {"enable_fd": True})

    def eval(self, arg):
        time.sleep(1.0)
        return [arg[0] ** 2]


@pytest.fixture(scope="module")
def slow() -> ca.Function:
    x = ca.MX.sym("x")
    f = _Slow()
    solver = ca.nlpsol("s", "ipopt", {"x": x, "f": f(x)}, {"print_time": 0, "ipopt.print_level": 0, "ipopt.sb": "yes"})
    solver.keep = f  # the callback must outlive the solver's construction
    return solver


def test_a_stalled_call_is_stopped_and_said_so(slow):
    t = time.perf_counter()
    res, stats = isolated.call(slow, {"x0": 3.0}, stop=lambda: isolated.STALLED if time.perf_counter() - t > 0.5 else None)
    assert res is None
    assert stats == {"return_status": isolated.STALLED, "success": False, "iter_count": 0}
    assert time.perf_counter() - t < 5.0


def test_a_call_past_its_wall_time_is_stopped_and_said_so(slow):
    t = time.perf_counter()
    res, stats = isolated.call(slow, {"x0": 3.0}, max_wall_s=0.5)
    assert res is None and stats["return_status"] == isolated.OUT_OF_TIME
    assert time.perf_counter() - t < 5.0
