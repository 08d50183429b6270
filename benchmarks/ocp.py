"""OCP performance: NLP size, iterations and time per homotopy stage, per case.

Run: ``python benchmarks/ocp.py [--case m22g] [--solver hybrid|ipopt|fatrop] [--guess FILE] [--baseline] [--json]``
(``--solver`` defaults to the case file's).
The high-fidelity preparation (bringing the rotor into rub, the initial
guess) is timed apart from the solve. ``--guess`` solves as ``relev recover
--guess`` does: the initial guess is the simulation of a trajectory solved
before, and one IPOPT homotopy runs from ``hold_sigma_start`` with every
terminal condition (how the committed 24 g, 24 g TDB-only and 13.5 g results
were made).

Each stage's row gives its iterations, seconds per iteration and the share
of its time outside the function evaluations (the linear solver's
factorisations and solves, and the solver's own bookkeeping); the solver
builds say which solvers came from the cache (:mod:`relev.ocp.solver_cache`:
run twice to time the reload).

``--baseline`` solves again with the earlier path (:data:`BASELINE`: IPOPT's
default warm-start push, MX derivatives, the homotopy to its end) and prints
the ratio of the two, measured in one run.

``--replan N`` then re-plans the solved case from ``N`` perturbed rub states
(the robustness study's draws, :data:`REPLAN_SEED`, measured at the
keyphasor instant) with :class:`relev.ocp.replan.Replanner` on the nominal
solve's NLP and multipliers, under the robustness study's caps
(:func:`relev.ocp.robustness_replan.replan_options`); it prints each re-plan's time and iterations,
their median against the :data:`REPLAN_GOAL_S` goal, and whether each plan,
played on its perturbed plant, ends contact-free.

``--compare-linear`` times IPOPT's first iterations from the initial guess
under MUMPS orderings and scalings instead (median of ``--repeats`` runs, with
the ratio to IPOPT's defaults); ``--compare-expand`` the same with IPOPT's
derivatives stagewise (the default), from the NLP expanded to SX, or from
its MX graph, with the share of an iteration spent evaluating them and the
solver's build time.
Every stage reports ``evaluation_time_s``, the rest of its time being mostly
the KKT factorisation.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time
from pathlib import Path

import numpy as np

from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.assembly import build_sim_model
from relev.model.simulation.inputs import SpeedProfile
from relev.model.simulation.result import RECOVERED_WINDOW_S
from relev.model.simulation.runner import SimOptions
from relev.model.trajectory import InputTrajectory
from relev.ocp.case import Case, load_case
from relev.ocp.nlp import RecoveryNlp
from relev.ocp.perturbation import Perturbation, keyed_state, keyphasor_start_s, perturbed_rub, play
from relev.ocp.problem import build_nlp
from relev.ocp.recover import Recovery, check_origin, initial_guess, trajectory_of
from relev.ocp.replan import Replanner
from relev.ocp.robustness_replan import replan_options
from relev.ocp.solver import SolverOptions, options_for, solve
from relev.ocp.solver_cache import SOURCE_WORDS
from relev.ocp.start import prepare

GOAL_S = 60.0
REPLAN_GOAL_S = 10.0
REPLAN_SEED = 0
# (label, SolverOptions changes); the first is the ratios' base
LINEAR_SETTINGS = [
    ("IPOPT default (auto ordering, scaling 77)", {"mumps_pivot_order": 7, "mumps_scaling": 77}),
    ("AMD", {"mumps_pivot_order": 0, "mumps_scaling": 77}),
    ("AMF", {"mumps_pivot_order": 2, "mumps_scaling": 77}),
    ("auto ordering, no MUMPS scaling", {"mumps_pivot_order": 7, "mumps_scaling": 0}),
    ("METIS", {"mumps_pivot_order": 5, "mumps_scaling": 77}),
    ("METIS, no MUMPS scaling", {"mumps_pivot_order": 5, "mumps_scaling": 0}),
]
BASELINE = {"warm_start_push": 1e-3, "ipopt_derivatives": "mx", "polish_from_sigma": None}
"""The path before the warm-start push, the stagewise IPOPT derivatives and the closing solve."""
EXPAND_SETTINGS = [
    ("stagewise derivatives (the default)", {"ipopt_derivatives": "stagewise"}),
    ("NLP expanded to SX", {"ipopt_derivatives": "expand"}),
    ("MX functions", {"ipopt_derivatives": "mx"}),
]


def time_first_iterations(nlp: RecoveryNlp, z0: np.ndarray, opts: SolverOptions, repeats: int) -> dict[str, float]:
    """Medians over ``repeats`` runs of IPOPT's first ``opts.max_iter`` iterations from ``z0``."""
    per_it, build, share = [], [], []
    for _ in range(repeats):
        sol = solve(nlp, z0, opts)
        st = sol.stages[0]
        per_it.append(st.time_s / max(st.iterations, 1))
        build.append(sol.build_time_s)
        share.append(st.evaluation_share)
    return {
        "s_per_iteration": statistics.median(per_it),
        "solver_build_s": statistics.median(build),
        "evaluation_share": statistics.median(share),
    }


def compare(
    nlp: RecoveryNlp,
    z0: np.ndarray,
    settings: list[tuple[str, dict]],
    base: SolverOptions,
    iterations: int,
    repeats: int,
    as_json: bool,
) -> None:
    """Time IPOPT's first iterations under each ``(label, SolverOptions changes)``; ratios to the first."""
    rows = []
    for label, changes in settings:
        opts = dataclasses.replace(base, solver="ipopt", max_iter=iterations, progress=False, **changes)
        rows.append({"setting": label, **changes, **time_first_iterations(nlp, z0, opts, repeats)})
    for r in rows:
        r["ratio_to_first"] = r["s_per_iteration"] / rows[0]["s_per_iteration"]
    if as_json:
        print(json.dumps(rows, indent=2))
        return
    print(f"first {iterations} IPOPT iterations from the initial guess, median of {repeats}")
    for r in rows:
        print(
            f"{r['setting']:<44} {r['s_per_iteration']:.3f} s/iteration  x{r['ratio_to_first']:.2f}  "
            f"(function evaluations {100 * r['evaluation_share']:.0f} %, solver build {r['solver_build_s']:.1f} s)"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="m22g")
    ap.add_argument("--solver", choices=("hybrid", "ipopt", "fatrop"), help="default: the case file's")
    ap.add_argument("--guess", type=Path, help="warm start from a trajectory solved before (as recover --guess)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--compare-linear", action="store_true", help="time MUMPS orderings on the first iterations")
    ap.add_argument("--compare-expand", action="store_true", help="time IPOPT with stagewise, SX-expanded and MX derivatives")
    ap.add_argument("--iterations", type=int, default=12, help="with --compare-linear or --compare-expand")
    ap.add_argument("--repeats", type=int, default=3, help="with --compare-linear or --compare-expand")
    ap.add_argument(
        "--baseline", action="store_true", help="also solve with the earlier path (BASELINE) and print the ratio of the two"
    )
    ap.add_argument("--replan", type=int, default=0, metavar="N", help="then re-plan from N perturbed rub states")
    args = ap.parse_args()
    rig = load_rig()
    rotor = build_rotor(rig)
    sm = build_sim_model(rig, rotor)
    case = load_case(args.case, rig)
    guess = InputTrajectory.read(args.guess, rig) if args.guess else None
    if guess is not None:
        check_origin(case, guess)
    t0 = time.perf_counter()
    su = prepare(case, rig, rotor, sm, guess_inputs=None if guess is None else guess.to_table())
    t_prep = time.perf_counter() - t0
    t0 = time.perf_counter()
    nlp = build_nlp(case, su.model, su.x_init, su.x_guess, su.lam_guess_n, su.x_orbit)
    t_build = time.perf_counter() - t0
    z0 = initial_guess(nlp, su)
    if args.compare_linear or args.compare_expand:
        settings = LINEAR_SETTINGS if args.compare_linear else EXPAND_SETTINGS
        compare(nlp, z0, settings, options_for(case), args.iterations, args.repeats, args.json)
        return
    opts = dataclasses.replace(options_for(case, progress=not args.json), solver=args.solver or case.solver)
    runs = [("default", opts)] + ([("baseline", dataclasses.replace(opts, **BASELINE))] if args.baseline else [])
    outs = []
    for label, o in runs:
        if not args.json:
            print(f"== {label}" + ("" if label == "default" else f": {BASELINE}"))
        out, sol = run(args, case, nlp, z0, o, guess, t_prep, t_build)
        outs.append(out)
        if label == "default" and args.replan:
            if not sol.success:
                raise SystemExit("the nominal solve did not converge: nothing to re-plan from")
            sim = SimOptions(energy_audit="off", progress=False)
            capped = dataclasses.replace(replan_options(case), progress=not args.json)
            planner = Replanner(Recovery(case, su, nlp, sol), rig, rotor, sm, capped, sim)
            out["replan"] = replans(planner, args.replan, args.json)
    if args.baseline and not args.json:
        a, b = outs
        print(
            f"default against baseline: homotopy {a['homotopy_total_s']:.1f} s / {b['homotopy_total_s']:.1f} s "
            f"= {a['homotopy_total_s'] / b['homotopy_total_s']:.2f}; "
            f"iterations {a['iterations_total']} / {b['iterations_total']}; "
            f"predicted peak {a['predicted_peak_N']:.1f} N / {b['predicted_peak_N']:.1f} N"
        )
    if args.json:
        print(json.dumps(outs if args.baseline else outs[0], indent=2))


def run(
    args: argparse.Namespace,
    case: Case,
    nlp: RecoveryNlp,
    z0: np.ndarray,
    opts: SolverOptions,
    guess: InputTrajectory | None,
    t_prep: float,
    t_build: float,
) -> dict:
    """Solve once with ``opts`` and report: a table per stage, or the figures as a dict."""
    sol = solve(nlp, z0, opts, warm_start=guess is not None)
    # a warm start runs IPOPT only (ocp.solver.solve)
    solver_name = "ipopt" if guess is not None else opts.solver
    how = f"{solver_name} (warm start)" if guess is not None else solver_name
    total = t_build + sol.build_time_s + sol.solve_time_s
    iterations = sum(s.iterations for s in sol.stages)
    s_per_it = sol.solve_time_s / max(iterations, 1)
    # what is left of an iteration without the function evaluations: the
    # KKT factorisation and solves, which no option here shortened much
    linear_s_per_it = sum(s.time_s - s.evaluation_time_s for s in sol.stages) / max(iterations, 1)
    allowed = GOAL_S / s_per_it if s_per_it > 0 else float("inf")
    sizes = sorted(set(nlp.structure["nx"]))
    out = {
        "case": case.name,
        "solver": solver_name,
        "guess": str(args.guess) if guess is not None else None,
        "n_variables": sol.n_variables,
        "n_constraints": sol.n_constraints,
        "n_states_per_node": sizes,
        "intervals": case.n_intervals,
        "prepare_s": t_prep,
        "nlp_build_s": t_build,
        "solver_build_s": sol.build_time_s,
        "solver_builds": sol.solver_builds,
        "solve_s": sol.solve_time_s,
        "homotopy_total_s": total,
        "iterations_total": iterations,
        "s_per_iteration": s_per_it,
        "linear_algebra_s_per_iteration": linear_s_per_it,
        "iterations_the_goal_allows": allowed,
        "goal_s": GOAL_S,
        "ratio_to_goal": total / GOAL_S,
        "stages": [s.__dict__ for s in sol.stages],
        "success": sol.success,
        "predicted_peak_N": sol.predicted_peak_contact_force_N,
    }
    if args.json:
        return out, sol
    print(
        f"{case.name} with {how}: {sol.n_variables} variables, {sol.n_constraints} constraints, "
        f"{'/'.join(map(str, sizes))} states per node, {case.n_intervals} intervals"
    )
    print(f"prepare (high-fidelity rub + guess) {t_prep:.1f} s; NLP build {t_build:.1f} s; solver build {sol.build_time_s:.1f} s")
    for b in sol.solver_builds:
        how = SOURCE_WORDS.get(b["source"], "built")
        print(f"  {b['solver']}{' (warm)' if b['warm'] else ''}: {how} in {b['time_s']:.1f} s")
    print(
        "stage  sigma    solver          status                       iterations  time (s)  s/iteration  linear solver"
        "  regularised"
    )
    for k, s in enumerate(sol.stages):
        per_it = s.time_s / max(s.iterations, 1)
        sigma = "fixed" if s.active_set_fixed else f"{s.sigma:.0e}"
        # what an iteration spends outside the function evaluations: the KKT factorisation and solves
        print(
            f"{k + 1:5d}  {sigma:<6} {' '.join(filter(None, (s.solver, s.barrier))):<15} {s.status:<28} "
            f"{s.iterations:10d}  {s.time_s:8.1f}  {per_it:11.3f}  {100 * (1 - s.evaluation_share):12.0f} %"
            f"  {s.regularised_iterations:11d}"
        )
    print(f"homotopy total {total:.1f} s ({total / GOAL_S:.2f} x the {GOAL_S:.0f} s goal); converged: {sol.success}")
    print(
        f"{iterations} iterations at {s_per_it:.2f} s each, {linear_s_per_it:.2f} s of it outside the function "
        f"evaluations; at that rate the goal allows {allowed:.0f} iterations"
    )
    return out, sol


def replans(planner: Replanner, n: int, as_json: bool) -> dict:
    """Re-plan from the first ``n`` perturbed rub states of the robustness draws; time each, play each on its plant."""
    case, rig, rotor = planner.case, planner.rig, planner.rotor
    opt = planner.sim_options
    speed = SpeedProfile.constant(case.speed_rad_s)
    table = trajectory_of(planner.nominal).to_table()
    rows, k = [], 0
    while len(rows) < n:
        p = Perturbation.draw(REPLAN_SEED, k, len(case.unbalance.disks), case.revolution_s)
        k += 1
        sm, ub, into = perturbed_rub(p, case, rig, rotor, opt)
        if into.stopped or not into.in_rub:
            continue
        t_key = keyphasor_start_s(case.ocp_start_s + p.start_shift_s, table.offset_s, case.revolution_s)
        keyed = dataclasses.replace(table, offset_s=t_key)
        measured = keyed_state(sm, ub, speed, into.run, keyed, opt)
        t0 = time.perf_counter()
        rec = planner.plan(measured, keyed)
        wall = time.perf_counter() - t0
        sol = rec.solution
        row = {
            "sample": p.index,
            "wall_s": wall,
            "solver_build_s": sol.build_time_s,
            "iterations": [[s.iterations for s in a.stages] for a in rec.attempts],
            "converged": sol.success,
            "predicted_peak_N": sol.predicted_peak_contact_force_N,
            "contact_free_when_played": None,
        }
        if sol.success:
            end = t_key + case.horizon_s + RECOVERED_WINDOW_S
            run = play(sm, speed, ub, trajectory_of(rec).to_table(), end, opt, measured.final_state)
            row["contact_free_when_played"] = run.contact_free_at_end
        rows.append(row)
        if not as_json:
            print(
                f"re-plan {len(rows)} (sample {p.index}): {wall:.1f} s, iterations {row['iterations']}, "
                f"{'converged' if sol.success else sol.status}, predicted peak {row['predicted_peak_N']:.0f} N, "
                f"contact-free when played: {row['contact_free_when_played']}"
            )
    walls = [r["wall_s"] for r in rows]
    summary = {
        "samples": rows,
        "seed": REPLAN_SEED,
        "median_wall_s": statistics.median(walls),
        "goal_s": REPLAN_GOAL_S,
        "converged": sum(r["converged"] for r in rows),
        "contact_free_when_played": sum(bool(r["contact_free_when_played"]) for r in rows),
    }
    if not as_json:
        print(
            f"re-plan median {summary['median_wall_s']:.1f} s ({summary['median_wall_s'] / REPLAN_GOAL_S:.1f} x the "
            f"{REPLAN_GOAL_S:.0f} s goal) over {n}; converged {summary['converged']}, "
            f"contact-free when played {summary['contact_free_when_played']}"
        )
    return summary


if __name__ == "__main__":
    main()
