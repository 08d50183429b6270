"""Write a recovery strategy of your own on what the rig measures.

A strategy is a class with ``rate_hz``, ``start(layout)`` and
``update(measurement) -> Command``. The simulator calls ``update`` at that
rate with the AMB sensor displacements, coil currents, TDB-plane probes,
piston positions and keyphasor (nothing else: any other attribute raises),
and holds the returned AMB currents and piston demands until the next call.

Here a strategy moves only the TDB that is touching: the rotor's offset from
the ring (probe minus piston) tells which. It runs from the 22 g case's rub
next to the paper's follow law in the kernel (the rotor's true position at
every step) and the same law sampled at 20 kHz. Run from the repository root
(``--quick``: 0.1 s after the rub instead of 0.6 s)::

    python examples/feedback_strategy.py [--noise-um 1.0] [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from relev.analysis.sampled_strategies import as_sampled
from relev.analysis.strategies import paper_strategy
from relev.model.output import write_json
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.assembly import build_sim_model
from relev.model.simulation.feedback import Command, Layout, Measurement, Sensors
from relev.model.simulation.inputs import SimSetup, SpeedProfile
from relev.model.simulation.rub import Outcome
from relev.model.simulation.runner import SimOptions, simulate
from relev.ocp.case import load_case
from relev.ocp.start import case_rub


class FollowTheTouchingTdb:
    """Each TDB follows the rotor (demand = probed rotor position, the
    kernel limits it to the stroke) while the rotor is within ``margin_m``
    of its ring's clearance, and lets go otherwise."""

    rate_hz = 20_000.0

    def __init__(self, start_s: float, margin_m: float = 20e-6):
        self.start_s, self.margin_m = start_s, margin_m

    def start(self, layout: Layout) -> None:
        self.axes = layout.piston_axes_xy  # row k: piston axis k in (x, y)
        self.n_tdb = len(layout.tdb_names)
        self.near_m = layout.tdb_clearance_m - self.margin_m

    def update(self, m: Measurement) -> Command:
        demand = np.zeros(2 * self.n_tdb)
        if m.t_s < self.start_s:
            return Command(tdb_demand_m=demand)
        for j in range(self.n_tdb):
            rotor_xy = m.tdb_probe_m[2 * j : 2 * j + 2]
            ring_xy = self.axes.T @ m.piston_m[2 * j : 2 * j + 2]  # the ring sits on its piston
            if np.hypot(*(rotor_xy - ring_xy)) > self.near_m:
                demand[2 * j : 2 * j + 2] = self.axes @ rotor_xy
        return Command(tdb_demand_m=demand)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--noise-um", type=float, default=1.0, help="sensor noise, um rms (default: %(default)s)")
    parser.add_argument("--quick", action="store_true", help="0.1 s after the rub instead of 0.6 s")
    parser.add_argument("--out", type=Path, default=Path("out/examples/feedback_strategy"), help="output folder")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    rig = load_rig()
    rotor = build_rotor(rig)
    sm = build_sim_model(rig, rotor)
    case = load_case("m22g", rig)
    rub = case_rub(case, rig, sm)
    print(f"case {case.name}: at t = {rub.t_s:g} s the rotor rubs on TDB {', '.join(rub.rubbing)}")
    ub = case.unbalance.unbalance(rig)
    speed = SpeedProfile.constant(case.speed_rad_s)
    span = 0.1 if args.quick else 0.6

    follow, _ = paper_strategy("tdb_together", rotor, rig, ub, case.speed_rad_s, rub.t_s, rub.rubbing[0])
    kernel_law = SimSetup(span, speed, ub, True, follow=follow)
    noisy = Sensors(displacement_noise_m=args.noise_um * 1e-6)
    mine = SimSetup(span, speed, ub, True, strategies=[FollowTheTouchingTdb(rub.t_s)], sensors=noisy)
    setups = {
        "paper law in the kernel": kernel_law,
        "paper law at 20 kHz": as_sampled(kernel_law),
        "follow the touching TDB": mine,
    }
    opt = SimOptions(progress=False)
    runs = {name: simulate(sm, setup, opt, rub.state) for name, setup in setups.items()}
    outcomes = {name: Outcome.of(run, rub.t_s) for name, run in runs.items()}
    write_json(
        args.out / "summary.json",
        {
            "case": case.name,
            "noise_m_rms": args.noise_um * 1e-6,
            "simulated_s": span,
            "runs": {name: o.to_dict() for name, o in outcomes.items()},
            "wall_time_s": {name: run.wall_time_s for name, run in runs.items()},
        },
    )
    for name, o in outcomes.items():
        print(f"{name}: {o.line()}, {runs[name].wall_time_s:.1f} s of wall time")
    print(f"wrote summary.json in {args.out}")


if __name__ == "__main__":
    main()
