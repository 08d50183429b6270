"""The paper's Figure 2: steady unbalance response at the TDBs against the clearance.

Shows the linear unbalance response of relev.analysis.unbalance_response: for
each speed the rotor-AMB closed loop (a python-control system) is evaluated at
the running frequency from the disk forces to the rotor displacement at the
TDBs, for 13.5 g on Disk 1, on Disks 1-2 and on all three disks. Where the
orbit radius exceeds the TDB clearance the linear rotor would touch its TDBs:
the speed band in which the contact studies sit. The script also draws the
Bode magnitude and phase of one of those transfer functions.

Run from the repository root (``--quick``: a coarser speed grid)::

    python examples/bode_figure2.py [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import control as ct
import matplotlib.pyplot as plt
import numpy as np

from relev.analysis.closed_loop import closed_loop
from relev.analysis.unbalance_response import figure2_cases, unbalance_response
from relev.model.output import save_figure, write_json
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a coarser speed grid")
    parser.add_argument(
        "--out", type=Path, default=Path("out/examples/bode_figure2"), help="output folder (default: %(default)s)"
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    rig = load_rig()
    rotor = build_rotor(rig)
    speeds = np.linspace(1.0, 3000.0, 300 if args.quick else 3000)

    # The paper's Figure 2 uses the equivalent springs and dampers k_me, c_me on
    # every AMB axis; bearing="controller" gives the designed loop instead.
    res = unbalance_response(rotor, rig, figure2_cases(rig), speeds, bearing="equivalent")
    figures = res.plot(args.out / "figure2")
    d = res.to_dict()

    # One transfer function of that loop, by signal name, as a Bode plot: rotor
    # displacement at TDB-A per force on Disk 1 (m/N). The speed, 840 rad/s,
    # sets the gyroscopic terms; the excitation frequency is swept.
    loop = closed_loop(rotor, rig, 840.0, bearing="equivalent")
    g = loop["tdb_A_x", "disk1_fx"]
    w = np.geomspace(10.0, 1e4, 400)
    resp = ct.frequency_response(g, w)
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax_m.loglog(w, resp.magnitude)
    ax_m.set_ylabel("|tdb_A_x / disk1_fx| (m/N)")
    ax_p.semilogx(w, np.degrees(np.unwrap(resp.phase)))
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (rad/s)")
    for a in (ax_m, ax_p):
        a.grid(True, which="both", alpha=0.3)
    fig.suptitle("Equivalent-bearing loop at 840 rad/s")
    figures += save_figure(fig, args.out / "bode_tdb_A")

    d["figures"] = [str(p) for p in figures]
    write_json(args.out / "summary.json", d)
    for case, stations in d["cases"].items():
        for st, v in stations.items():
            bands = ", ".join(f"{a:.0f}-{b:.0f}" for a, b in v["bands_above_clearance_rad_s"]) or "none"
            print(
                f"{case:<8} {st}: peak {v['peak_amplitude_m'] * 1e3:.3f} mm at {v['peak_speed_rad_s']:.0f} rad/s; "
                f"above the clearance {bands} rad/s"
            )
    print(f"wrote {len(figures)} figures and summary.json in {args.out}")


if __name__ == "__main__":
    main()
