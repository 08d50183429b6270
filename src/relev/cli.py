"""The ``relev`` command: one entry point, one subcommand per job.

Every subcommand takes ``--rig FILE`` (default: the embedded Bath rig),
``--out DIR`` and ``--json``. With ``--json`` the machine-readable summary is
the only thing on stdout; progress and messages go to stderr. A bad input
file gives one message naming the file and the key, a bad option one
naming the option (:mod:`relev.options`), and exit code 2, before any work;
Ctrl-C gives ``relev: interrupted`` and exit code 130.

This module only builds the parser and dispatches: :data:`SUBCOMMANDS` names
each subcommand's options and its implementation (``module:function``),
imported when the subcommand runs, so ``relev --help`` loads no numerical
library beyond numpy. The commands' shared helpers are in
:mod:`relev.command`, their defaults in :mod:`relev.defaults`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from relev import defaults as D
from relev.command import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    CommandFailed,
    bad_input_errors,
    names_help,
)
from relev.options import HelpFormatter, Parser, nonnegative_int, positive_float, positive_int

# --- options -----------------------------------------------------------------


def _common(p: argparse.ArgumentParser, out_default: str) -> None:
    p.add_argument("--rig", metavar="FILE", help="rig TOML file (default: the embedded Bath rig)")
    p.add_argument("--out", metavar="DIR", default=out_default, help="output directory")
    p.add_argument("--json", action="store_true", help="print a machine-readable summary on stdout (and nothing else)")
    p.add_argument("--pdf", action="store_true", help="write PDF figures beside the PNG ones")


def _case(p: argparse.ArgumentParser) -> None:
    p.add_argument("--case", required=True, help=f"case: {names_help('case')} (ocp/cases), or a TOML file")


def _dask(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=positive_int, metavar="N", help="local cluster workers (default: one per core)")


def _no_options(p: argparse.ArgumentParser) -> None:
    pass


def _allow_other_rig(p: argparse.ArgumentParser, option: str) -> None:
    p.add_argument(
        "--allow-other-rig",
        action="store_true",
        help=f"accept a {option} file whose metadata 'rig_hash' names another rig than --rig "
        "(its inputs are replayed as they are)",
    )


def _amb(p: argparse.ArgumentParser) -> None:
    p.add_argument("--design", action="store_true", help="design the gains from the rig targets and print them as TOML")


def _campbell(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--max-speed", type=positive_float, metavar="RAD_S", default=D.CAMPBELL_MAX_SPEED_RAD_S, help="highest speed, rad/s"
    )


def _bode(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--bearing",
        choices=("equivalent", "controller"),
        default="equivalent",
        help="AMB model: the linearised k_me/c_me (the paper's) or the designed loop",
    )


def _reduce(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cutoff", type=positive_float, metavar="RAD_S", default=D.REDUCE_CUTOFF_RAD_S, help="mode cutoff, rad/s")


def _simulate(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help=f"scenario: {names_help('scenario')} (analysis/scenarios), or a TOML file")
    p.add_argument("--inputs", metavar="FILE", help="replay AMB/TDB input trajectories (CSV, MAT or NPZ) (default: none)")
    _allow_other_rig(p, "--inputs")
    p.add_argument("--step", type=positive_float, metavar="S", help="Newmark step, s (default: the simulator default)")
    p.add_argument(
        "--free-step",
        type=positive_float,
        metavar="S",
        help="a longer step while every TDB is clear of contact, a whole multiple of --step, s "
        "(default: --step throughout; benchmarks/simulator_accuracy.py measures what it costs in accuracy)",
    )
    p.add_argument(
        "--contact-form",
        choices=("standard", "paper"),
        default="standard",
        help="Hertz compliance: standard (1-nu^2, TDB radius) or as printed in the paper",
    )
    p.add_argument("--reduced", action="store_true", help="use the modally reduced rotor")
    p.add_argument(
        "--ensemble",
        type=positive_int,
        default=1,
        metavar="N",
        help="also run N-1 copies from initial states perturbed by 1e-12 (relative) and report each outcome's share; "
        "a scenario whose runs disagree is marked fragile (default 1: the nominal run alone)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _grid(p: argparse.ArgumentParser) -> None:
    """The speed x unbalance grid of ``relev map`` and ``relev orbits``."""
    p.add_argument(
        "--speeds",
        type=positive_float,
        nargs=3,
        metavar=("FROM", "TO", "STEP"),
        default=D.MAP_SPEEDS_RAD_S,
        help="speed grid, rad/s",
    )
    p.add_argument(
        "--masses-g",
        type=positive_float,
        nargs="+",
        metavar="G",
        default=D.MAP_MASSES_G,
        help="unbalance mass per disk, g, increasing",
    )


def _orbits(p: argparse.ArgumentParser) -> None:
    _grid(p)
    p.add_argument("--harmonics", type=positive_int, default=5, metavar="H", help="harmonics of the running speed kept")
    p.add_argument(
        "--seed",
        type=positive_float,
        nargs=2,
        metavar=("SPEED", "G"),
        help="speed (rad/s) and mass per disk (g) of the simulated rub the rub branch starts from (default: the grid's highest)",
    )
    p.add_argument("--no-stability", action="store_true", help="skip the Floquet multipliers of the rub orbits")
    p.add_argument(
        "--region-only",
        action="store_true",
        help="only the folds and grazing (the co-existence region), not the rub orbits at the grid's masses",
    )
    p.add_argument("--validate", action="store_true", help="also compare six orbits with the high-fidelity simulator")


SENSITIVITY_PARAMETERS = ("loop", "bias", "spacing", "disks", "tdb_mass", "friction")
"""The parameters of :func:`relev.analysis.orbit_sensitivity.default_variants`."""


def _sensitivity(p: argparse.ArgumentParser) -> None:
    p.add_argument("--harmonics", type=positive_int, default=5, metavar="H", help="harmonics of the running speed kept")
    p.add_argument(
        "--only",
        nargs="+",
        choices=SENSITIVITY_PARAMETERS,
        metavar="PARAMETER",
        help=f"run only these parameters' variants ({', '.join(SENSITIVITY_PARAMETERS)}) (default: all)",
    )


def _map(p: argparse.ArgumentParser) -> None:
    _grid(p)
    p.add_argument("--force", type=positive_float, metavar="N", default=D.MAP_FORCE_N, help="disturbance force on Disk 2, N")
    p.add_argument("--duration", type=positive_float, metavar="S", default=D.MAP_DURATION_S, help="disturbance duration, s")
    p.add_argument(
        "--observe", type=positive_float, metavar="S", default=D.MAP_OBSERVE_S, help="time watched after the disturbance, s"
    )
    p.add_argument("--workers", type=positive_int, metavar="N", help="worker processes (default: one per core)")


def _recover(p: argparse.ArgumentParser) -> None:
    _case(p)
    p.add_argument("--inputs", choices=("amb", "tdb", "both"), help="restrict the inputs (default: the case's)")
    p.add_argument(
        "--objective",
        choices=("energy", "peak"),
        help="integral of lambda^2 or the peak force (epigraph) (default: the case's)",
    )
    p.add_argument(
        "--guess",
        metavar="FILE",
        help="warm start from a trajectory solved before for this case (CSV, MAT or NPZ): the initial guess is its "
        "simulation and one IPOPT homotopy runs from sigma = 1e-2 with every condition in place "
        "(default: the case's heuristic guess, the TDBs following the rotor)",
    )
    _allow_other_rig(p, "--guess")


def _schedules(p: argparse.ArgumentParser) -> None:
    _case(p)
    p.add_argument(
        "--strokes-mm",
        type=positive_float,
        nargs="+",
        metavar="MM",
        default=D.STROKE_SCAN_MM,
        help="TDB radial strokes for the follow schedules, mm",
    )


def _reduction_replay(p: argparse.ArgumentParser) -> None:
    _case(p)
    p.add_argument(
        "--trajectory", required=True, metavar="FILE", help="input trajectory from the case's OCP start (CSV, MAT or NPZ)"
    )
    _allow_other_rig(p, "--trajectory")
    p.add_argument(
        "--cutoffs-rad-s",
        type=positive_float,
        nargs="+",
        metavar="RAD_S",
        default=D.REDUCTION_CUTOFFS_RAD_S,
        help="mode cutoffs of the reduced rotors, rad/s",
    )


def _sweep(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", help=f"sweep SPEC: {names_help('sweep SPEC')} (analysis/sweep_specs), or a TOML file")
    _dask(p)


def _atlas(p: argparse.ArgumentParser) -> None:
    p.add_argument("table", help="a sweep results table (CSV)")


def _convert(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="a time series or input trajectory (CSV, MAT or NPZ)")
    p.add_argument(
        "--to", nargs="+", choices=("csv", "mat", "npz"), default=["csv", "mat"], metavar="FORMAT", help="csv, mat or npz"
    )


def _robustness(p: argparse.ArgumentParser) -> None:
    _case(p)
    p.add_argument("--samples", type=positive_int, metavar="N", default=D.ROBUSTNESS_SAMPLES, help="number of perturbed samples")
    p.add_argument("--seed", type=nonnegative_int, default=D.ROBUSTNESS_SEED, help="random seed")
    p.add_argument("--trajectory", metavar="FILE", help="the exported optimal inputs (default: from --recovery-dir)")
    _allow_other_rig(p, "--trajectory")
    p.add_argument(
        "--recovery-dir", metavar="DIR", default=D.ROBUSTNESS_RECOVERY_DIR, help="where 'relev recover' wrote the case"
    )
    p.add_argument("--step", type=positive_float, metavar="S", default=D.ROBUSTNESS_STEP_S, help="simulator step, s")
    p.add_argument(
        "--replan-samples",
        type=nonnegative_int,
        default=0,
        metavar="N",
        help="also re-solve the OCP from the measured state on the first N samples (an OCP solve each, 10+ min)",
    )
    p.add_argument(
        "--without-plan",
        action="store_true",
        help="no optimal trajectory: the release-and-hold and the paper's strategies only (a case not solved yet)",
    )
    p.add_argument(
        "--perturb",
        nargs="+",
        choices=D.ROBUSTNESS_KINDS,
        metavar="KIND",
        help="draw only these perturbations (mass, phase, start, friction, amb, stiffness, noise), the rest nominal "
        "(written as robustness_<case>_<kinds>) (default: all)",
    )
    _dask(p)


def _results(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--only",
        nargs="+",
        metavar="PART",
        help=f"only these parts ({' '.join(D.RESULT_PARTS)}; index: the index alone) (default: all, then the index)",
    )
    p.add_argument(
        "--cases",
        nargs="+",
        metavar="CASE",
        help="only these cases in the case-based parts (schedules, recover, reduction_replay, robustness) (default: all)",
    )


@dataclass(frozen=True)
class Subcommand:
    name: str
    help: str
    """One line, in ``relev --help`` and atop ``relev NAME --help``."""
    out: str
    """The default ``--out``."""
    options: Callable[[argparse.ArgumentParser], None]
    """Adds the subcommand's own options (after the common ones)."""
    run: str
    """``module:function`` taking the parsed arguments, imported when the subcommand runs."""


SUBCOMMANDS = (
    Subcommand(
        "rig", "print the resolved rig (SI units) and its FE mesh", "out/rig", _no_options, "relev.linear_commands:cmd_rig"
    ),
    Subcommand(
        "amb",
        "AMB loop: gains, equivalent coefficients, margins, sensitivity, stability",
        "out/amb",
        _amb,
        "relev.linear_commands:cmd_amb",
    ),
    Subcommand(
        "campbell",
        "Campbell diagram and critical speeds (k_me/c_me and designed loop)",
        "out/campbell",
        _campbell,
        "relev.linear_commands:cmd_campbell",
    ),
    Subcommand(
        "bode",
        "steady unbalance response at the TDBs (the paper's Figure 2)",
        "out/bode",
        _bode,
        "relev.linear_commands:cmd_bode",
    ),
    Subcommand(
        "reduce",
        "modal reduction: frequency and response errors against the full model",
        "out/reduce",
        _reduce,
        "relev.linear_commands:cmd_reduce",
    ),
    Subcommand(
        "simulate",
        "high-fidelity simulation of a scenario (fig3 ... fig7 or a file)",
        "out/simulate",
        _simulate,
        "relev.sim_commands:cmd_simulate",
    ),
    Subcommand(
        "map", "speed x unbalance map of persistent rub after a disturbance", "out/map", _map, "relev.sim_commands:cmd_map"
    ),
    Subcommand(
        "orbits",
        "periodic orbits by harmonic balance: branches, folds, Floquet stability, co-existence region",
        "out/orbits",
        _orbits,
        "relev.orbit_commands:cmd_orbits",
    ),
    Subcommand(
        "sensitivity",
        "minimum rub unbalance against each rig parameter the paper does not state, by periodic orbits",
        "out/sensitivity",
        _sensitivity,
        "relev.orbit_commands:cmd_sensitivity",
    ),
    Subcommand(
        "recover",
        "optimal recovery of a case: OCP, export, high-fidelity replay, paper strategies",
        "out/recover",
        _recover,
        "relev.ocp_commands:cmd_recover",
    ),
    Subcommand(
        "schedules",
        "TDB-only schedules beyond the paper's from a case's OCP start, and a TDB stroke scan",
        "out/schedules",
        _schedules,
        "relev.ocp_commands:cmd_schedules",
    ),
    Subcommand(
        "reduction-replay",
        "a case's trajectory replayed on the full rotor and on reduced rotors (the cutoff an OCP needs)",
        "out/reduction_replay",
        _reduction_replay,
        "relev.ocp_commands:cmd_reduction_replay",
    ),
    Subcommand(
        "sweep",
        "speed x unbalance x disturbance x strategy sweep on Dask (resumable)",
        "out/sweep",
        _sweep,
        "relev.sweep_commands:cmd_sweep",
    ),
    Subcommand(
        "atlas", "draw the recoverability atlas from a stored sweep table", "out/sweep", _atlas, "relev.sweep_commands:cmd_atlas"
    ),
    Subcommand(
        "robustness",
        "success rate of the optimal trajectory under seeded perturbations, on Dask",
        "out/robustness",
        _robustness,
        "relev.sweep_commands:cmd_robustness",
    ),
    Subcommand(
        "convert",
        "a time series or input trajectory in another container (CSV, MAT, NPZ), with its units and metadata",
        "out/convert",
        _convert,
        "relev.file_commands:cmd_convert",
    ),
    Subcommand(
        "results",
        "regenerate the committed results/ (figures, summaries, index)",
        "results",
        _results,
        "relev.results:cmd_results",
    ),
)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="relev",
        description="Re-levitation of flexible AMB rotors from persistent touchdown-bearing contact.",
        epilog="'relev COMMAND --help' lists a command's options. Exit codes: 0 done, 1 the run did not achieve "
        "its goal, 2 bad input, 130 interrupted.",
        formatter_class=HelpFormatter,
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for c in SUBCOMMANDS:
        s = sub.add_parser(c.name, help=c.help, description=c.help[:1].upper() + c.help[1:] + ".", formatter_class=HelpFormatter)
        _common(s, c.out)
        c.options(s)
        s.set_defaults(run=c.run)
    return p


def implementation(ref: str) -> Callable[[argparse.Namespace], Any]:
    """The function ``module:function`` names (importing its module)."""
    module, _, func = ref.partition(":")
    return getattr(importlib.import_module(module), func)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        implementation(args.run)(args)
    except CommandFailed as exc:
        sys.stderr.write(f"relev: {exc}\n")
        return EXIT_FAILED
    except KeyboardInterrupt:
        sys.stderr.write("relev: interrupted\n")
        return EXIT_INTERRUPTED
    except Exception as exc:
        if not isinstance(exc, bad_input_errors()):
            raise
        sys.stderr.write(f"relev: error: {exc}\n")
        return EXIT_BAD_INPUT
    return EXIT_OK


if __name__ == "__main__":
    raise SystemExit(main())
