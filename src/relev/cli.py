"""The ``relev`` command: one entry point, one subcommand per job.

Every subcommand takes ``--rig FILE`` (default: the embedded Bath rig),
``--out DIR`` and ``--json``. With ``--json`` the machine-readable summary is
the only thing on stdout; progress and messages go to stderr. A bad input
file gives one message naming the file and the key, and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from relev.model.config import ConfigError
from relev.model.output import to_json
from relev.model.timeseries import TimeSeriesError
from relev.model.trajectory import TrajectoryError

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1


class CommandFailed(Exception):
    """A run that completed but did not achieve its goal (exit code 1)."""


class BadInput(Exception):
    """A bad argument other than a file's key (a table, a scheduler address): exit code 2."""


def _common(p: argparse.ArgumentParser, out_default: str) -> None:
    p.add_argument("--rig", metavar="FILE", help="rig TOML file (default: the embedded Bath rig)")
    p.add_argument("--out", metavar="DIR", default=out_default, help=f"output directory (default: {out_default})")
    p.add_argument("--json", action="store_true", help="print a machine-readable summary on stdout")
    p.add_argument("--pdf", action="store_true", help="write PDF figures beside the PNG ones")


def _numbers(p: argparse.ArgumentParser, flag: str, default: list[float], what: str) -> None:
    """A list-of-numbers option whose help names its default."""
    shown = " ".join(f"{x:g}" for x in default)
    p.add_argument(flag, type=float, nargs="+", default=default, help=f"{what} (default {shown})")


def _dask(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=int, help="local cluster workers (default: one per core)")


def build_parser() -> argparse.ArgumentParser:
    from relev import linear_commands as lc
    from relev import ocp_commands as oc
    from relev import sim_commands as sc
    from relev import sweep_commands as wc

    p = argparse.ArgumentParser(
        prog="relev",
        description="Re-levitation of flexible AMB rotors from persistent touchdown-bearing contact.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    c = sub.add_parser("rig", help="print the resolved rig (SI units) and its FE mesh")
    _common(c, "out/rig")
    c.set_defaults(func=lc.cmd_rig)

    c = sub.add_parser("amb", help="AMB loop: gains, equivalent coefficients, margins, sensitivity, stability")
    _common(c, "out/amb")
    c.add_argument("--design", action="store_true", help="design the gains from the rig targets and print them as TOML")
    c.set_defaults(func=lc.cmd_amb)

    c = sub.add_parser("campbell", help="Campbell diagram and critical speeds (k_me/c_me and designed loop)")
    _common(c, "out/campbell")
    c.add_argument("--max-speed", type=float, default=3000.0, help="highest speed, rad/s (default 3000)")
    c.set_defaults(func=lc.cmd_campbell)

    c = sub.add_parser("bode", help="steady unbalance response at the TDBs (the paper's Figure 2)")
    _common(c, "out/bode")
    c.add_argument(
        "--bearing",
        choices=("equivalent", "controller"),
        default="equivalent",
        help="linearised k_me/c_me (paper) or the designed loop",
    )
    c.set_defaults(func=lc.cmd_bode)

    c = sub.add_parser("reduce", help="modal reduction: frequency and response errors against the full model")
    _common(c, "out/reduce")
    c.add_argument("--cutoff", type=float, default=6000.0, help="mode cutoff, rad/s (default 6000)")
    c.set_defaults(func=lc.cmd_reduce)

    c = sub.add_parser("simulate", help="high-fidelity simulation of a scenario (fig3 ... fig7 or a file)")
    _common(c, "out/simulate")
    c.add_argument("scenario", help="scenario name in analysis/scenarios or a TOML file")
    c.add_argument("--inputs", metavar="FILE", help="replay AMB/TDB input trajectories (CSV, MAT or NPZ)")
    c.add_argument("--step", type=float, help="Newmark step, s (default: the simulator default)")
    c.add_argument(
        "--contact-form",
        choices=("standard", "paper"),
        default="standard",
        help="Hertz compliance: standard (1-nu^2, TDB radius) or as printed in the paper",
    )
    c.add_argument("--reduced", action="store_true", help="use the modally reduced rotor (never the default)")
    c.add_argument(
        "--ensemble",
        type=int,
        default=1,
        metavar="N",
        help="also run N-1 copies from initial states perturbed by 1e-12 (relative) and report each outcome's share; "
        "a scenario whose runs disagree is marked fragile (default 1: the nominal run alone)",
    )
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.set_defaults(func=sc.cmd_simulate)

    c = sub.add_parser("map", help="speed x unbalance map of persistent rub after a disturbance")
    _common(c, "out/map")
    c.add_argument("--speeds", type=float, nargs=3, metavar=("FROM", "TO", "STEP"), default=(850.0, 1150.0, 25.0))
    c.add_argument("--masses-g", type=float, nargs="+", default=[7.5, 10.0, 12.0, 13.5, 15.0, 17.0, 20.0, 23.0])
    c.add_argument("--force", type=float, default=600.0, help="disturbance force on Disk 2, N")
    c.add_argument("--duration", type=float, default=0.1, help="disturbance duration, s")
    c.add_argument("--observe", type=float, default=1.0, help="time watched after the disturbance, s")
    c.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    c.set_defaults(func=sc.cmd_map)

    c = sub.add_parser("recover", help="optimal recovery of a case: OCP, export, high-fidelity replay, paper strategies")
    _common(c, "out/recover")
    c.add_argument("--case", required=True, help="case name in ocp/cases or a TOML file")
    c.add_argument("--inputs", choices=("amb", "tdb", "both"), help="restrict the inputs (default: the case's)")
    c.add_argument("--objective", choices=("energy", "peak"), help="integral of lambda^2 or the peak force (epigraph)")
    c.add_argument(
        "--guess",
        metavar="FILE",
        help="warm start from a trajectory solved before for this case (CSV, MAT or NPZ): the initial guess is its "
        "simulation and one IPOPT homotopy runs from sigma = 1e-2 with every condition in place",
    )
    c.set_defaults(func=oc.cmd_recover)

    c = sub.add_parser("schedules", help="TDB-only schedules beyond the paper's from a case's OCP start, and a TDB stroke scan")
    _common(c, "out/schedules")
    c.add_argument("--case", required=True, help="case name in ocp/cases or a TOML file")
    _numbers(c, "--strokes-mm", oc.STROKE_SCAN_MM, "TDB radial strokes for the follow schedules, mm")
    c.set_defaults(func=oc.cmd_schedules)

    c = sub.add_parser(
        "reduction-replay", help="a case's trajectory replayed on the full rotor and on reduced rotors (the cutoff an OCP needs)"
    )
    _common(c, "out/reduction_replay")
    c.add_argument("--case", required=True, help="case name in ocp/cases or a TOML file")
    c.add_argument(
        "--trajectory", required=True, metavar="FILE", help="input trajectory from the case's OCP start (CSV, MAT or NPZ)"
    )
    _numbers(c, "--cutoffs-rad-s", oc.REDUCTION_CUTOFFS_RAD_S, "mode cutoffs of the reduced rotors, rad/s")
    c.set_defaults(func=oc.cmd_reduction_replay)

    c = sub.add_parser("sweep", help="speed x unbalance x disturbance x strategy sweep on Dask (resumable)")
    _common(c, "out/sweep")
    c.add_argument("spec", help="sweep SPEC: a name in analysis/sweeps or a TOML file")
    _dask(c)
    c.set_defaults(func=wc.cmd_sweep)

    c = sub.add_parser("atlas", help="draw the recoverability atlas from a stored sweep table")
    _common(c, "out/sweep")
    c.add_argument("table", help="a sweep results table (CSV)")
    c.set_defaults(func=wc.cmd_atlas)

    c = sub.add_parser("robustness", help="success rate of the optimal trajectory under seeded perturbations, on Dask")
    _common(c, "out/robustness")
    c.add_argument("--case", required=True, help="case name in ocp/cases or a TOML file")
    c.add_argument("--samples", type=int, default=200, help="number of perturbed samples (default 200)")
    c.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    c.add_argument("--trajectory", metavar="FILE", help="the exported optimal inputs (default: from --recovery-dir)")
    c.add_argument("--recovery-dir", default="results/recovery", help="where 'relev recover' wrote the case")
    c.add_argument("--step", type=float, default=1e-5, help="simulator step, s (default 1e-5)")
    c.add_argument(
        "--replan-samples",
        type=int,
        default=0,
        metavar="N",
        help="also re-solve the OCP from the measured state on the first N samples (an OCP solve each, 10+ min; default 0)",
    )
    _dask(c)
    c.set_defaults(func=wc.cmd_robustness)

    c = sub.add_parser("results", help="regenerate the committed results/ (figures, summaries, index)")
    _common(c, "results")
    c.add_argument(
        "--only",
        nargs="+",
        help=f"only these parts ({' '.join(sc.RESULT_PARTS)}; index: the index alone)",
    )
    c.set_defaults(func=sc.cmd_results)
    return p


def emit(args: argparse.Namespace, summary: Any, text: Callable[[], str] | None = None) -> None:
    """Print the summary as JSON (``--json``) or as text."""
    if args.json:
        sys.stdout.write(to_json(summary) + "\n")
    elif text is not None:
        sys.stdout.write(text() + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except (ConfigError, TrajectoryError, TimeSeriesError) as exc:
        sys.stderr.write(f"relev: error: {exc}\n")
        return EXIT_BAD_INPUT
    except BadInput as exc:
        sys.stderr.write(f"relev: error: {exc}\n")
        return EXIT_BAD_INPUT
    except CommandFailed as exc:
        sys.stderr.write(f"relev: {exc}\n")
        return EXIT_FAILED
    except KeyboardInterrupt:
        sys.stderr.write("relev: interrupted\n")
        return 130
    return 0


def out_dir(args: argparse.Namespace) -> Path:
    p = Path(args.out)
    p.mkdir(parents=True, exist_ok=True)
    return p


if __name__ == "__main__":
    # Run the imported module, not this __main__ copy: the commands raise
    # relev.cli's exception classes, which this copy would not catch.
    from relev import cli

    raise SystemExit(cli.main())
