"""OCP performance: NLP size, iterations and time per homotopy stage, per case.

Run: ``python benchmarks/ocp.py [--case m22g] [--solver hybrid|ipopt|fatrop] [--json]``.
The high-fidelity preparation (bringing the rotor into rub, the initial
guess) is timed apart from the solve.

``--compare-linear`` times IPOPT's first iterations from the initial guess
under MUMPS orderings and scalings instead (median of ``--repeats`` runs, with
the ratio to IPOPT's defaults): nearly all of an iteration is the
factorisation of the KKT matrix.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import relev  # noqa: F401  (single-threaded BLAS, as under the CLI)

# isort: split

from model.rig import load_rig
from model.rotor import build_rotor
from model.simulation.assembly import build_sim_model
from ocp.case import load_case
from ocp.problem import RecoveryNlp, build_nlp
from ocp.recover import initial_guess
from ocp.setup import prepare
from ocp.solver import SolverOptions, options_for, solve

GOAL_S = 60.0
# (label, mumps_pivot_order, mumps_scaling); IPOPT's defaults first: they are the ratios' base
LINEAR_SETTINGS = [
    ("IPOPT default (auto ordering, scaling 77)", 7, 77),
    ("AMD", 0, 77),
    ("AMF", 2, 77),
    ("auto ordering, no MUMPS scaling", 7, 0),
    ("PORD", 4, 77),
    ("PORD, no MUMPS scaling", 4, 0),
]


def compare_linear(nlp: RecoveryNlp, z0: np.ndarray, base: SolverOptions, iterations: int, repeats: int, as_json: bool) -> None:
    rows = []
    for label, order, scaling in LINEAR_SETTINGS:
        opts = dataclasses.replace(
            base, solver="ipopt", max_iter=iterations, mumps_pivot_order=order, mumps_scaling=scaling, progress=False
        )
        per_it = []
        for _ in range(repeats):
            st = solve(nlp, z0, opts).stages[0]
            per_it.append(st.time_s / max(st.iterations, 1))
        rows.append({"setting": label, "pivot_order": order, "scaling": scaling, "s_per_iteration": statistics.median(per_it)})
    for r in rows:
        r["ratio_to_default"] = r["s_per_iteration"] / rows[0]["s_per_iteration"]
    if as_json:
        print(json.dumps(rows, indent=2))
        return
    print(f"first {iterations} IPOPT iterations from the initial guess, median of {repeats}")
    for r in rows:
        print(f"{r['setting']:<44} {r['s_per_iteration']:.3f} s/iteration  x{r['ratio_to_default']:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="m22g")
    ap.add_argument("--solver", default="hybrid", choices=("hybrid", "ipopt", "fatrop"))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--compare-linear", action="store_true", help="time MUMPS orderings on the first iterations")
    ap.add_argument("--iterations", type=int, default=12, help="with --compare-linear")
    ap.add_argument("--repeats", type=int, default=3, help="with --compare-linear")
    args = ap.parse_args()
    rig = load_rig()
    rotor = build_rotor(rig)
    sm = build_sim_model(rig, rotor)
    case = load_case(args.case, rig)
    t0 = time.perf_counter()
    su = prepare(case, rig, rotor, sm)
    t_prep = time.perf_counter() - t0
    t0 = time.perf_counter()
    nlp = build_nlp(case, su.model, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    t_build = time.perf_counter() - t0
    z0 = initial_guess(nlp, su)
    if args.compare_linear:
        compare_linear(nlp, z0, options_for(case), args.iterations, args.repeats, args.json)
        return
    opts = dataclasses.replace(options_for(case, progress=not args.json), solver=args.solver)
    sol = solve(nlp, z0, opts)
    total = t_build + sol.build_time_s + sol.solve_time_s
    out = {
        "case": case.name,
        "solver": args.solver,
        "n_variables": sol.n_variables,
        "n_constraints": sol.n_constraints,
        "n_states_per_node": nlp.layout.ns,
        "intervals": case.n_intervals,
        "prepare_s": t_prep,
        "nlp_build_s": t_build,
        "solver_build_s": sol.build_time_s,
        "solve_s": sol.solve_time_s,
        "homotopy_total_s": total,
        "goal_s": GOAL_S,
        "ratio_to_goal": total / GOAL_S,
        "stages": [s.__dict__ for s in sol.stages],
        "success": sol.success,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(
        f"{case.name} with {args.solver}: {sol.n_variables} variables, {sol.n_constraints} constraints, "
        f"{nlp.layout.ns} states per node, {case.n_intervals} intervals"
    )
    print(f"prepare (high-fidelity rub + guess) {t_prep:.1f} s; NLP build {t_build:.1f} s; solver build {sol.build_time_s:.1f} s")
    print("stage  sigma    status                       iterations  time (s)  s/iteration")
    for k, s in enumerate(sol.stages):
        per_it = s.time_s / max(s.iterations, 1)
        print(f"{k + 1:5d}  {s.sigma:.0e}  {s.status:<28} {s.iterations:10d}  {s.time_s:8.1f}  {per_it:.3f}")
    print(f"homotopy total {total:.1f} s ({total / GOAL_S:.2f} x the {GOAL_S:.0f} s goal); converged: {sol.success}")


if __name__ == "__main__":
    main()
