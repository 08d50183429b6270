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
library beyond numpy. Each subcommand's own options are in
:mod:`relev.cli_options`, the commands' shared helpers in
:mod:`relev.command`, their defaults in :mod:`relev.defaults`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from relev.cli_options import (
    amb_options,
    atlas_options,
    bode_options,
    campbell_options,
    common_options,
    convert_options,
    map_options,
    no_options,
    orbits_options,
    recover_options,
    reduce_options,
    reduction_replay_options,
    results_options,
    robustness_options,
    schedules_options,
    sensitivity_options,
    simulate_options,
    sweep_options,
)
from relev.command import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    CommandFailed,
    bad_input_errors,
)
from relev.options import HelpFormatter, Parser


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
        "rig", "print the resolved rig (SI units) and its FE mesh", "out/rig", no_options, "relev.linear_commands:cmd_rig"
    ),
    Subcommand(
        "amb",
        "AMB loop: gains, equivalent coefficients, margins, sensitivity, stability",
        "out/amb",
        amb_options,
        "relev.linear_commands:cmd_amb",
    ),
    Subcommand(
        "campbell",
        "Campbell diagram and critical speeds (k_me/c_me and designed loop)",
        "out/campbell",
        campbell_options,
        "relev.linear_commands:cmd_campbell",
    ),
    Subcommand(
        "bode",
        "steady unbalance response at the TDBs (the paper's Figure 2)",
        "out/bode",
        bode_options,
        "relev.linear_commands:cmd_bode",
    ),
    Subcommand(
        "reduce",
        "modal reduction: frequency and response errors against the full model",
        "out/reduce",
        reduce_options,
        "relev.linear_commands:cmd_reduce",
    ),
    Subcommand(
        "simulate",
        "high-fidelity simulation of a scenario (fig3 ... fig7 or a file)",
        "out/simulate",
        simulate_options,
        "relev.sim_commands:cmd_simulate",
    ),
    Subcommand(
        "map", "speed x unbalance map of persistent rub after a disturbance", "out/map", map_options, "relev.sim_commands:cmd_map"
    ),
    Subcommand(
        "orbits",
        "periodic orbits by harmonic balance: branches, folds, Floquet stability, co-existence region",
        "out/orbits",
        orbits_options,
        "relev.orbit_commands:cmd_orbits",
    ),
    Subcommand(
        "sensitivity",
        "minimum rub unbalance against each rig parameter the paper does not state, by periodic orbits",
        "out/sensitivity",
        sensitivity_options,
        "relev.orbit_commands:cmd_sensitivity",
    ),
    Subcommand(
        "recover",
        "optimal recovery of a case: OCP, export, high-fidelity replay, paper strategies",
        "out/recover",
        recover_options,
        "relev.ocp_commands:cmd_recover",
    ),
    Subcommand(
        "schedules",
        "TDB-only schedules beyond the paper's from a case's OCP start, and a TDB stroke scan",
        "out/schedules",
        schedules_options,
        "relev.ocp_commands:cmd_schedules",
    ),
    Subcommand(
        "reduction-replay",
        "a case's trajectory replayed on the full rotor and on reduced rotors (the cutoff an OCP needs)",
        "out/reduction_replay",
        reduction_replay_options,
        "relev.ocp_commands:cmd_reduction_replay",
    ),
    Subcommand(
        "sweep",
        "speed x unbalance x disturbance x strategy sweep on Dask (resumable)",
        "out/sweep",
        sweep_options,
        "relev.sweep_commands:cmd_sweep",
    ),
    Subcommand(
        "atlas",
        "draw the recoverability atlas from a stored sweep table",
        "out/sweep",
        atlas_options,
        "relev.sweep_commands:cmd_atlas",
    ),
    Subcommand(
        "robustness",
        "success rate of the optimal trajectory under seeded perturbations, on Dask",
        "out/robustness",
        robustness_options,
        "relev.sweep_commands:cmd_robustness",
    ),
    Subcommand(
        "convert",
        "a time series or input trajectory in another container (CSV, MAT, NPZ), with its units and metadata",
        "out/convert",
        convert_options,
        "relev.file_commands:cmd_convert",
    ),
    Subcommand(
        "results",
        "regenerate the committed results/ (figures, summaries, index)",
        "results",
        results_options,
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
        common_options(s, c.out)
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
