"""What a sampled strategy's own update costs, against the rig's controller budget.

Run: ``python benchmarks/strategy.py [--json]``.

Brings the 22 g case into rub and runs, from that state, each sampled
strategy with 1 um of sensor noise, timing every ``update`` call (the
strategy's own compute, between its measurement and its command):

* the release-and-hold strategy (:mod:`relev.analysis.release_and_hold`),
  balanced from the orbit before the blow;
* the paper's follow law and synchronous currents
  (:mod:`relev.analysis.sampled_strategies`);
* the case's committed optimal plan, played from its start.

Each runs over the span where it acts (the release-and-hold strategy's
updates are counted until it stops, after which it returns at once). Prints
the median and the 99th percentile (us) per strategy against a 100 us
budget (a 10 kHz controller with room for its I/O), and the share of
updates over budget. The machine is noisy: the figures are one run's.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from relev.analysis.release_and_hold import ReleaseAndHold, compensation_from_orbit, orbit_before_blow
from relev.analysis.sampled_strategies import FollowRotor, PlanPlayback, SynchronousCompensation
from relev.analysis.strategies import synchronous_compensation
from relev.model.simulation.assembly import load_models
from relev.model.simulation.feedback import Command, Layout, Measurement, Sensors
from relev.model.simulation.inputs import SimSetup, SpeedProfile
from relev.model.simulation.rub import bring_into_rub
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.trajectory import InputTrajectory
from relev.ocp.case import load_case

BUDGET_US = 100.0
ROOT = Path(__file__).resolve().parents[1]


class Timed:
    """A strategy whose every update is timed."""

    def __init__(self, inner: object):
        self.inner = inner
        self.rate_hz = inner.rate_hz
        self.times_ns: list[int] = []

    def start(self, layout: Layout) -> None:
        self.inner.start(layout)

    def update(self, m: Measurement) -> Command:
        t = time.perf_counter_ns()
        cmd = self.inner.update(m)
        if getattr(self.inner, "phase", "release") != "done":
            self.times_ns.append(time.perf_counter_ns() - t)
        return cmd


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rig, rotor, sm = load_models(None)
    case = load_case("m22g", rig)
    ub = case.unbalance.unbalance(rig)
    speed = SpeedProfile.constant(case.speed_rad_s)
    opt = SimOptions(progress=False, energy_audit="off")
    into = bring_into_rub(sm, ub, speed, case.disturbance, case.settle_s, opt)
    run, st = into.run, into.run.final_state
    t0 = float(st.t_s)
    blow = case.disturbance.start_s
    orbit = orbit_before_blow(run, speed.angle(run.time_s), blow - 0.15, blow, 1e-6, np.random.default_rng(0))
    plan = InputTrajectory.read(ROOT / "results/recovery/m22g/optimal_inputs.npz", rig).to_table()
    sync = synchronous_compensation(rotor, rig, ub.subset(("disk2", "disk3")), case.speed_rad_s, t0, t0 + 0.4)
    strategies = {
        "release_and_hold": (ReleaseAndHold(compensation_from_orbit(rotor, rig, case.speed_rad_s, orbit), t0), 1.2),
        "follow_rotor": (FollowRotor(into.loaded_tdb, t0), 0.3),
        "synchronous_compensation": (SynchronousCompensation(sync), 0.4),
        "plan_playback": (PlanPlayback(plan), float(plan.times_s[-1])),
    }
    rows = {}
    for name, (strategy, span) in strategies.items():
        timed = Timed(strategy)
        setup = SimSetup(span, speed, ub, True, strategies=[timed], sensors=Sensors(1e-6))
        res = simulate(sm, setup, opt, st)
        us = np.array(timed.times_ns) / 1e3
        rows[name] = {
            "updates": len(us),
            "rate_hz": strategy.rate_hz,
            "median_us": float(np.median(us)),
            "p99_us": float(np.percentile(us, 99)),
            "max_us": float(us.max()),
            "over_budget_share": float(np.mean(us > BUDGET_US)),
            "run_wall_per_simulated_s": res.wall_time_s / res.simulated_time_s,
        }
    out = {"budget_us": BUDGET_US, "case": case.name, "strategies": rows}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"strategy updates from the {case.name} rub, 1 um sensor noise; budget {BUDGET_US:.0f} us")
    print("strategy                    updates  median us  p99 us  max us  over budget  run s/s")
    for name, r in rows.items():
        print(
            f"{name:26s}  {r['updates']:7d}  {r['median_us']:9.1f}  {r['p99_us']:6.1f}  {r['max_us']:6.0f}"
            f"  {100 * r['over_budget_share']:9.2f} %  {r['run_wall_per_simulated_s']:7.2f}"
        )


if __name__ == "__main__":
    main()
