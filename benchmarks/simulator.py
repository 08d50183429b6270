"""Simulator performance: wall time per simulated second of the fig7 scenario, lever by lever.

Run: ``python benchmarks/simulator.py [--repeats N] [--scenario NAME] [--json]``.

Reports, for the full FE model, the median wall time per simulated second
over ``--repeats`` runs alternated in one process (the JIT compile is done
first and timed apart), the number of steps, the cost per step, the ratio to
the CLI default (``SimOptions.adaptive()``: 5e-6 s at impacts, 1.5e-5 s in a
held rub, 4e-5 s clear of contact, sampled energy audit) and to the 0.34 s/s of a
compiled Newmark prototype of the same model, for each lever:

* the energy audit (``SimOptions.energy_audit``): sampled (each recorded
  step's energy identity checked), full (every step's dissipation summed
  into the run's balance) and off;
* the step: fixed 1e-5 s, 2e-5 s and 5e-6 s;
* the free step (``SimOptions.free_step_s``): 4e-5 s clear of contact with
  1e-5 s or 5e-6 s in and near it, and 2e-5 s with 5e-6 s;
* the rub step (``SimOptions.rub_step_s``): 1e-5 s, and the CLI default without it;
* the feedback interface (:mod:`relev.model.simulation.feedback`): the
  scenario's strategies run as sampled strategies at 20 kHz and 10 kHz
  (:func:`relev.analysis.sampled_strategies.as_sampled`) instead of the
  kernel's per-step law, and an idle strategy at 20 kHz on top of the
  kernel's law, which is the interface's own cost.

What each lever costs in accuracy is measured by
``benchmarks/simulator_accuracy.py``; the side-by-side comparison with ROSS
by ``benchmarks/ross_rubbing.py``. The scenario's outcome is printed with
each row: fig7 ends free or in rub at rounding level, and a rub run costs
more steps at the contact step.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from dataclasses import replace

from relev.analysis.sampled_strategies import as_sampled
from relev.analysis.scenario import Scenario, load_scenario
from relev.analysis.scenario_run import ScenarioRun, run_scenario
from relev.model.rig import Rig, load_rig
from relev.model.rotor import Rotor, build_rotor
from relev.model.simulation.assembly import build_sim_model
from relev.model.simulation.feedback import Command
from relev.model.simulation.runner import SimOptions, simulate

PROTOTYPE_S_PER_S = 0.34
# (step s, free step s or None, rub step s or None, energy audit (SimOptions.energy_audit),
# strategies); the first is the CLI default. strategies: "kernel" (the kernel's per-step law), "sampled R" (as_sampled
# at R Hz, on a fixed step), "idle" (the kernel's law plus a strategy at 20 kHz that commands nothing)
CONFIGS = (
    (5e-6, 4e-5, 1.5e-5, "sampled", "kernel"),
    (5e-6, 4e-5, 1.5e-5, "full", "kernel"),
    (5e-6, 4e-5, 1.5e-5, "off", "kernel"),
    (5e-6, 4e-5, 1e-5, "sampled", "kernel"),
    (5e-6, 4e-5, None, "sampled", "kernel"),
    (1e-5, None, None, "full", "kernel"),
    (1e-5, None, None, "off", "kernel"),
    (2e-5, None, None, "sampled", "kernel"),
    (5e-6, None, None, "sampled", "kernel"),
    (1e-5, 4e-5, None, "sampled", "kernel"),
    (5e-6, 2e-5, None, "sampled", "kernel"),
    (1e-5, None, None, "full", "sampled 20000"),
    (1e-5, None, None, "full", "sampled 10000"),
    (1e-5, None, None, "full", "idle"),
)
RECORD_S = 1e-4


class Idle:
    """A strategy that reads a measurement and commands nothing."""

    rate_hz = 20_000.0

    def start(self, layout: object) -> None:
        pass

    def update(self, measurement: object) -> Command:
        return Command()


def run(sc: Scenario, rig: Rig, rotor: Rotor, opt: SimOptions, strategies: str) -> ScenarioRun:
    """The scenario with its strategies run as ``strategies`` says (see CONFIGS)."""
    if strategies == "kernel":
        return run_scenario(sc, rig, rotor, opt)
    setup = sc.setup(rotor, rig)
    setup = replace(setup, strategies=[Idle()]) if strategies == "idle" else as_sampled(setup, float(strategies.split()[1]))
    return ScenarioRun(sc, simulate(build_sim_model(rig, rotor), setup, opt), rig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenario", default="fig7")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rig = load_rig()
    rotor = build_rotor(rig)
    sc = load_scenario(args.scenario, rig)
    t0 = time.perf_counter()
    run_scenario(sc, rig, rotor, SimOptions.adaptive(progress=False))
    first = time.perf_counter() - t0
    rows = []
    walls: dict[tuple, list[float]] = {c: [] for c in CONFIGS}
    last = {}
    for _ in range(args.repeats):
        for c in CONFIGS:
            step, free, rub, audit, strategies = c
            # samples every 0.1 ms, or the whole number of free and rub steps above it
            opt = SimOptions(step_s=step, record_every=round(RECORD_S / step), energy_audit=audit, progress=False)
            opt = opt.with_steps(free, rub)
            done = run(sc, rig, rotor, opt, strategies)
            walls[c].append(done.result.wall_time_s / done.result.simulated_time_s)
            last[c] = done
    default = statistics.median(walls[CONFIGS[0]])
    for c in CONFIGS:
        step, free, rub, audit, strategies = c
        r = last[c].result
        med = statistics.median(walls[c])
        rows.append(
            {
                "step_s": step,
                "free_step_s": free,
                "rub_step_s": rub,
                "energy_audit": audit,
                "newton_iterations_mean": r.newton_iterations_mean,
                "strategies": strategies,
                "median_wall_per_simulated_s": med,
                "min": min(walls[c]),
                "max": max(walls[c]),
                "steps_per_simulated_s": r.steps / r.simulated_time_s,
                "cost_per_step_us": med / (r.steps / r.simulated_time_s) * 1e6,
                "ratio_to_default": med / default,
                "ratio_to_prototype": med / PROTOTYPE_S_PER_S,
                "run_status": r.status,
                "outcome": last[c].outcome,
                "simulated_s": r.simulated_time_s,
            }
        )
    fastest = min(rows, key=lambda r: r["median_wall_per_simulated_s"])
    out = {
        "scenario": sc.name,
        "model": f"full FE, {rotor.n_dof} rotor coordinates + 4 TDB",
        "first_run_including_jit_s": first,
        "repeats": args.repeats,
        "rows": rows,
        "ratio_default_to_fastest": default / fastest["median_wall_per_simulated_s"],
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{sc.name} on the full model ({rotor.n_dof} rotor DOF); first run incl. JIT {first:.1f} s")
    print(f"run status: {rows[0]['run_status']} ({rows[0]['simulated_s']:.3f} s simulated)")
    print(
        "step (s)  free (s)  rub (s)  audit    strategies     median s/s  [min, max]       steps/s  us/step  Newton  "
        "x default  x proto  outcome"
    )
    for r in rows:
        free, rub = (f"{r[k]:<7.2g}" if r[k] else "-      " for k in ("free_step_s", "rub_step_s"))
        print(
            f"{r['step_s']:.0e}   {free}   {rub}  {r['energy_audit']:7s}  {r['strategies']:13s}  "
            f"{r['median_wall_per_simulated_s']:.3f}"
            f"   [{r['min']:.3f}, {r['max']:.3f}]   {r['steps_per_simulated_s']:7.0f}  {r['cost_per_step_us']:6.2f}"
            f"  {r['newton_iterations_mean']:5.2f}"
            f"   {r['ratio_to_default']:7.2f}    {r['ratio_to_prototype']:7.2f}   {r['outcome']}"
        )
    print(f"CLI default / fastest: {out['ratio_default_to_fastest']:.2f}")


if __name__ == "__main__":
    main()
