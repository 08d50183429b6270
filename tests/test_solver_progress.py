"""Live solver progress: the iteration table read from either solver, standard output restored."""

from __future__ import annotations

import casadi as ca
import pytest

from relev.ocp.solver_progress import SOLVER_PRINT_LEVEL, IterationWatch


def _chain_nlp(n: int = 30) -> dict[str, ca.SX]:
    """x_{k+1} = x_k + u_k, minimise the inputs and the distance of x_N from 1 (stage-ordered)."""
    x = ca.SX.sym("x", n)
    u = ca.SX.sym("u", n - 1)
    z = ca.vertcat(*[v for k in range(n - 1) for v in (x[k], u[k])], x[n - 1])
    g = ca.vertcat(*[x[k + 1] - x[k] - u[k] for k in range(n - 1)])
    f = ca.sumsqr(u) + (x[n - 1] - 1) ** 4 + ca.sumsqr(x) * 1e-3
    return {"x": z, "f": f, "g": g}


@pytest.mark.parametrize("kind", ["ipopt", "fatrop"])
def test_the_iterations_reach_stderr_and_stdout_comes_back(kind, capfd):
    nlp = _chain_nlp()
    n_g = int(nlp["g"].numel())
    if kind == "ipopt":
        opts = {"ipopt.print_level": SOLVER_PRINT_LEVEL, "ipopt.sb": "yes", "print_time": 0}
    else:
        opts = {
            "structure_detection": "auto",
            "equality": [True] * n_g,
            "print_time": 0,
            "fatrop": {"print_level": SOLVER_PRINT_LEVEL},
        }
    solver = ca.nlpsol("chain", kind, nlp, opts)
    with IterationWatch("stage 1", every_s=0.0) as watch:
        res = solver(x0=0.0, lbg=0.0, ubg=0.0)
    print("after the solve")
    out, err = capfd.readouterr()
    assert solver.stats()["success"]
    assert watch.iterations == solver.stats()["iter_count"] > 0
    assert "stage 1: iteration 0, objective" in err and f"iteration {watch.iterations}," in err
    assert "objective" not in out and out.strip() == "after the solve"
    assert float(res["f"]) < 1.0
    assert watch.regularised == 0  # a convex problem: no iteration regularises its KKT matrix


def test_regularised_iterations_are_counted():
    """From x = 0.1 the double well's Hessian is negative: IPOPT regularises its KKT matrix there."""
    x = ca.SX.sym("x")
    solver = ca.nlpsol(
        "well", "ipopt", {"x": x, "f": x**4 - x**2}, {"ipopt.print_level": SOLVER_PRINT_LEVEL, "ipopt.sb": "yes", "print_time": 0}
    )
    with IterationWatch("well", every_s=1e9, report=False) as watch:
        solver(x0=0.1)
    assert solver.stats()["success"]
    assert 1 <= watch.regularised <= watch.iterations


def test_a_disabled_watch_leaves_the_output_alone(capfd):
    with IterationWatch("x", enabled=False) as watch:
        print("   3  1.0e+00 1.0e-01 1.0e-01  -1.0")
    out, err = capfd.readouterr()
    assert watch.iterations == 0 and "1.0e+00" in out and err == ""
