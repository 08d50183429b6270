"""Replay an input-trajectory file in the high-fidelity simulator.

Reads a trajectory (CSV, MAT or NPZ: AMB additive currents in A, TDB piston
demands in m; checked against the rig's channels, limits and hash), brings the
rotor of its case into rub, and replays the inputs open-loop from there on the
full FE rotor, next to the same run without inputs. By default: the committed
22 g optimum; a file from ``relev recover``, or one written in MATLAB with the
same channels, is replayed the same way. Run from the repository root
(``--quick``: the replay alone, without the reference run and the CSV)::

    python examples/replay_trajectory.py [--trajectory FILE] [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import matplotlib.pyplot as plt

from relev.model.output import save_figure, write_json
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.assembly import build_sim_model
from relev.model.simulation.rub import Outcome
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.trajectory import InputTrajectory
from relev.ocp.case import load_case
from relev.ocp.recover import check_origin
from relev.ocp.replay import replay_setup
from relev.ocp.start import case_rub

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trajectory", type=Path, default=ROOT / "results/recovery/m22g/optimal_inputs.npz")
    parser.add_argument("--quick", action="store_true", help="the replay alone, NPZ only")
    parser.add_argument(
        "--out", type=Path, default=Path("out/examples/replay_trajectory"), help="output folder (default: %(default)s)"
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    rig = load_rig()
    # read() refuses a file of another rig, a missing channel or an input beyond
    # the bias current or the piston stroke, with the file and channel named
    traj = InputTrajectory.read(args.trajectory, rig)
    case = load_case(traj.metadata["case"], rig)
    check_origin(case, traj)  # the file's t = 0 (metadata time_origin_s) must be where the case's OCP starts

    rotor = build_rotor(rig)
    sm = build_sim_model(rig, rotor)
    rub = case_rub(case, rig, sm)  # the case's blow and settling: the rub state the inputs were planned from
    print(f"case {case.name}: at t = {rub.t_s:g} s the rotor rubs on TDB {', '.join(rub.rubbing) or 'none'}")

    # the horizon of the case plus its replay_extra_s, the inputs at zero after the file's end
    setup = replay_setup(case, rig, traj)
    runs = {"trajectory": simulate(sm, setup, SimOptions(progress=False), rub.state)}
    if not args.quick:
        runs["no inputs"] = simulate(sm, dataclasses.replace(setup, inputs=[]), SimOptions(progress=False), rub.state)
    outcomes = {name: Outcome.of(run, rub.t_s) for name, run in runs.items()}

    fig, axes = plt.subplots(len(sm.tdb_names), 1, figsize=(7, 5), sharex=True)
    for ax, tdb in zip(axes, sm.tdb_names):
        for name, run in runs.items():
            ax.plot((run.time_s - rub.t_s) * 1e3, run.channels[f"tdb_{tdb}_contact_force_N"], lw=0.8, label=name)
        ax.set_ylabel(f"TDB-{tdb} contact force (N)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time after the trajectory's start (ms)")
    fig.suptitle(f"{args.trajectory.name} replayed from the {case.name} rub state")
    files = save_figure(fig, args.out / "contact_forces")
    files += runs["trajectory"].export(args.out / "replay", ("npz",) if args.quick else ("csv", "npz"))

    s = {"trajectory": str(args.trajectory), "metadata": traj.metadata, "case": case.name, "rubbing_at_start": rub.rubbing}
    s |= {"runs": {name: o.to_dict() for name, o in outcomes.items()}, "files": [str(p) for p in files]}
    write_json(args.out / "summary.json", s)
    for name, o in outcomes.items():
        print(f"{name}: {o.line()}")
    print(f"wrote {', '.join(p.name for p in files)} and summary.json in {args.out}")


if __name__ == "__main__":
    main()
