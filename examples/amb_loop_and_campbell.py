"""Design the AMB loop, verify it with python-control, and draw the Campbell diagram.

The linear side of relev on the embedded Bath rig: the controller gains
designed from the rig's equivalent stiffness and damping targets, the rotor on
its AMBs as one python-control system with named signals, the loop's margins,
sensitivities (ISO 14839-3 zones) and stability over speed, and the modes over
speed with the critical speeds. Run from the repository root (``--quick``:
coarser frequency and speed grids)::

    python examples/amb_loop_and_campbell.py [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from relev.analysis.amb_design import design_controller
from relev.analysis.amb_loop import analyse_amb_loop
from relev.analysis.campbell import campbell, plot_campbell
from relev.analysis.closed_loop import closed_loop, closed_loop_over_speed
from relev.model.output import write_json
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarser frequency and speed grids")
    parser.add_argument(
        "--out", type=Path, default=Path("out/examples/amb_loop_and_campbell"), help="output folder (default: %(default)s)"
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    rig = load_rig()  # the embedded Bath rig; load_rig("my_rig.toml") reads another
    rotor = build_rotor(rig)  # the Timoshenko FE rotor with the rig's lumped bodies

    # The rig file stores the gains as data; designing them again from its targets
    # (k_me, c_me at the design frequency) must give the same numbers.
    designed, stored = design_controller(rig), rig.controller
    names = ("proportional_a_m", "integral_a_m_s", "derivative_a_s_m")
    gain_error = max(abs(getattr(designed, n) / getattr(stored, n) - 1.0) for n in names)

    # The closed loop at the first flexural critical as a control.StateSpace: its
    # signals are named, so a transfer function is picked by name (m/N here).
    loop = closed_loop(rotor, rig, speed_rad_s=840.0)
    g = loop(1j * 840.0)[loop.find_output("tdb_A_x"), loop.find_input("disk2_fx")]
    stable_at_840 = bool(loop.poles().real.max() < 0.0)

    # Margins and sensitivity per axis with the other loops closed, and the
    # eigenvalues of the whole loop over the speed range.
    n_freq, n_speeds = (400, 7) if args.quick else (3000, 31)
    amb = analyse_amb_loop(rig, rotor, n_freq=n_freq, stability_speeds=np.linspace(0.0, 3000.0, n_speeds))
    figures = amb.plot(args.out)

    # Modes over speed: the paper's equivalent springs and dampers against the
    # designed loop (the designed loop is the one the simulator runs).
    speeds = np.linspace(0.0, 3000.0, 16 if args.quick else 61)
    models = [("equivalent", "k_me, c_me (paper)"), ("controller", "designed AMB loop")]
    results = [campbell(closed_loop_over_speed(rotor, rig, kind), rotor.nodes_m, speeds, label=lb) for kind, lb in models]
    figures += plot_campbell(results, args.out / "campbell")

    s = {"designed_vs_stored_gain_error": gain_error, "tdb_A_x_per_disk2_fx_at_840_rad_s_m_n": abs(g)}
    s |= {"stable_at_840_rad_s": stable_at_840, "stable_over_speed": amb.stable, "axes": [m.__dict__ for m in amb.margins]}
    s |= {"critical_speeds": {r.label: [c.to_dict() for c in r.critical_speeds] for r in results}}
    write_json(args.out / "summary.json", {**s, "figures": [str(p) for p in figures]})

    print(f"designed gains within {gain_error:.1e} of the stored ones; kp {designed.proportional_a_m:.5g} A/m")
    print(f"|tdb_A_x / disk2_fx| at 840 rad/s: {abs(g):.3g} m/N; stable at 840 rad/s {stable_at_840}, over speed {amb.stable}")
    print(f"worst peak sensitivity {amb.worst_peak_sensitivity:.2f} (ISO 14839-3 zone A below 3)")
    for r in results:
        print(f"{r.label}: critical speeds " + ", ".join(f"{c.kind} {c.speed_rad_s:.0f} rad/s" for c in r.critical_speeds))
    print(f"wrote {len(figures)} figures and summary.json in {args.out}")


if __name__ == "__main__":
    main()
