"""Optimal recovery of one case through relev's library: what ``relev recover`` does, step by step.

Load the rig and the case; bring the rotor into rub in the high-fidelity
simulator; solve the recovery OCP (progress on stderr); export a converged
solution as an input trajectory (an unconverged one is reported and never
exported); replay it in the simulator; run the paper's strategies from the
same rub state; draw the figure. The ``recover_<case>.py`` scripts run it for
each shipped case and say what ``--quick`` changes; it takes any case file::

    python examples/recover_case.py CASE [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from relev.model.output import write_json
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.assembly import build_sim_model
from relev.model.simulation.rub import Outcome
from relev.model.trajectory import InputTrajectory
from relev.ocp.case import load_case
from relev.ocp.recover import check_origin, solve_setup, trajectory_of
from relev.ocp.replay import paper_strategies, replay, replay_on_ocp_rotor
from relev.ocp.start import prepare

# --quick for the hour-scale cases: every step runs, and the capped solve ends
# unconverged (reported, nothing exported)
SMOKE_QUICK = {
    "horizon_revolutions": 2,
    "contact_revolutions": 1,
    "contact_intervals_per_revolution": 12,
    "solver": "ipopt",
    "max_iter_per_stage": 10,
}
Seed = Callable[..., InputTrajectory | None]  # seed(case, rig, sm, quick, out): a trajectory to warm-start from


def main(case_name: str | None = None, quick: dict[str, Any] | None = None, seed: Seed | None = None) -> None:
    """Recover ``case_name`` (None: the command line's); ``--quick`` replaces the case fields in ``quick``;
    ``seed`` gives a trajectory from the case's OCP start to warm-start the solve from (None: stop)."""
    # the running script's docstring is its help (what the case is, what --quick changes), its name the default --out
    doc, script = sys.modules["__main__"].__doc__, Path(sys.argv[0]).stem
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    if case_name is None:
        parser.add_argument("case", help="a shipped case name or a case file")
    parser.add_argument("--quick", action="store_true", help="a short run (above)")
    parser.add_argument("--out", type=Path, default=Path("out/examples", script), help="output folder (default: %(default)s)")
    args = parser.parse_args()
    (out := args.out).mkdir(parents=True, exist_ok=True)

    rig = load_rig()  # the embedded Bath rig
    case = load_case(case_name or args.case, rig)  # checked against the rig's stations and limits
    if args.quick:
        case = dataclasses.replace(case, **(quick or {}))
    rotor = build_rotor(rig)
    sm = build_sim_model(rig, rotor)  # the high-fidelity simulator's model of the rig
    guess = seed(case, rig, sm, args.quick, out) if seed else None
    if seed and guess is None:  # the seed has said why
        write_json(out / "summary.json", {"case": case.name, "warm_start": None})
        return
    if guess is not None:
        check_origin(case, guess)  # a warm start must begin where the OCP does

    # the blow and settling from the contact-free orbit; from that state, the
    # zero-input reference, the initial guess and the orbit to aim for
    setup = prepare(case, rig, rotor, sm, guess_inputs=guess.to_table() if guess else None)
    if setup.nothing_to_recover:
        blow = Outcome.of(setup.rub_run, 0.0)  # from t = 0: the orbit, the blow and the settling
        write_json(out / "summary.json", {"case": case.name, "nothing_to_recover": True, "blow": blow.to_dict()})
        print(f"case {case.name}: the blow drives the rotor onto the TDBs (peak {blow.peak_contact_force_N:.0f} N), but")
        print(f"  no TDB touches it at t = {setup.t0_s:g} s nor over the horizon after it: nothing to recover")
        return

    rec = solve_setup(setup, guess=guess)  # the NLP on the reduced model, along the homotopy
    if rec.solution.success:
        rec.trajectory = trajectory_of(rec)  # refuses an unconverged solution
        rec.files += [str(p) for p in rec.trajectory.write(out / "optimal_inputs", rig)]
        rec.replay = replay(rec, sm, rec.trajectory)
        rec.replay_ocp_rotor = replay_on_ocp_rotor(rec, rec.trajectory)  # the rotor reduction's share of a miss
    rec.strategies = paper_strategies(rec, rig, rotor, sm)  # 1 s of each, the most loaded TDB first
    rec.files += [str(p) for p in rec.plot(out / "recovery")]
    s = rec.summary()
    write_json(out / "summary.json", s)

    o = s["ocp"]
    print(f"case {case.name}: {case.horizon_revolutions} revolutions, {case.n_intervals} intervals; rubbing {setup.rubbing}")
    done = "converged" if o["success"] else "NOT converged, nothing exported"
    print(f"OCP {o['status']} ({done}) in {o['solve_time_s']:.0f} s; predicted peak {o['predicted_peak_contact_force_N']:.0f} N")
    for name, r in [("replay", s.get("replay")), ("replay, OCP's rotor", s.get("replay_ocp_rotor")), *s["strategies"].items()]:
        if r is not None:
            print(f"  {name}: {r['outcome']}, peak contact force {r['peak_contact_force_N']:.0f} N")
    print(f"wrote {', '.join(Path(f).name for f in rec.files)} and summary.json in {out}")


if __name__ == "__main__":
    main()
