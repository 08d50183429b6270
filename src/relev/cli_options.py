"""The options of each ``relev`` subcommand, beside the common ``--rig``, ``--out``, ``--json`` and ``--pdf``.

Each function adds one subcommand's own options to its parser;
:data:`relev.cli.SUBCOMMANDS` names them. Option values are checked here
(:mod:`relev.options`), so a bad one exits with code 2 before any work.
"""

from __future__ import annotations

import argparse

from relev import defaults as D
from relev.command import names_help
from relev.model.simulation.options import ADAPTIVE_ENERGY_AUDIT, ENERGY_AUDITS
from relev.options import nonnegative_int, positive_float, positive_int


def common_options(p: argparse.ArgumentParser, out_default: str) -> None:
    p.add_argument("--rig", metavar="FILE", help="rig TOML file (default: the embedded Bath rig)")
    p.add_argument("--out", metavar="DIR", default=out_default, help="output directory")
    p.add_argument("--json", action="store_true", help="print a machine-readable summary on stdout (and nothing else)")
    p.add_argument("--pdf", action="store_true", help="write PDF figures beside the PNG ones")


def case_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--case", required=True, help=f"case: {names_help('case')} (ocp/cases), or a TOML file")


def dask_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=positive_int, metavar="N", help="local cluster workers (default: one per core)")


def no_options(p: argparse.ArgumentParser) -> None:
    pass


def allow_other_rig(p: argparse.ArgumentParser, option: str) -> None:
    p.add_argument(
        "--allow-other-rig",
        action="store_true",
        help=f"accept a {option} file whose metadata 'rig_hash' names another rig than --rig "
        "(its inputs are replayed as they are)",
    )


def amb_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--design", action="store_true", help="design the gains from the rig targets and print them as TOML")


def campbell_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--max-speed", type=positive_float, metavar="RAD_S", default=D.CAMPBELL_MAX_SPEED_RAD_S, help="highest speed, rad/s"
    )


def bode_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--bearing",
        choices=("equivalent", "controller"),
        default="equivalent",
        help="AMB model: the linearised k_me/c_me (the paper's) or the designed loop",
    )


def reduce_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cutoff", type=positive_float, metavar="RAD_S", default=D.REDUCE_CUTOFF_RAD_S, help="mode cutoff, rad/s")


def simulate_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help=f"scenario: {names_help('scenario')} (analysis/scenarios), or a TOML file")
    p.add_argument("--inputs", metavar="FILE", help="replay AMB/TDB input trajectories (CSV, MAT or NPZ) (default: none)")
    allow_other_rig(p, "--inputs")
    p.add_argument(
        "--step",
        type=positive_float,
        metavar="S",
        help="Newmark step, s: in and near contact, and throughout unless --free-step or --rub-step is given "
        "(default: 5e-6 s, with a free step of 4e-5 s and a rub step of 1.5e-5 s)",
    )
    p.add_argument(
        "--free-step",
        type=positive_float,
        metavar="S",
        help="a longer step while every TDB is clear of contact, a whole multiple of --step, s "
        "(default: 4e-5 s without --step, none with it; benchmarks/simulator_accuracy.py measures what it costs in accuracy)",
    )
    p.add_argument(
        "--rub-step",
        type=positive_float,
        metavar="S",
        help="a longer step in a sustained contact (every TDB in contact throughout or not at all), "
        "a whole multiple of --step, s (default: 1.5e-5 s without --step, none with it)",
    )
    p.add_argument(
        "--energy-audit",
        choices=ENERGY_AUDITS,
        default=ADAPTIVE_ENERGY_AUDIT,
        help="sampled: the energy identity of recorded steps checked (each at the contact step, one in ten "
        "of the free and rub steps); full: every step's work and "
        f"dissipation summed into the run's balance (slower); off (default: {ADAPTIVE_ENERGY_AUDIT})",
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


def grid_options(p: argparse.ArgumentParser) -> None:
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


def orbits_options(p: argparse.ArgumentParser) -> None:
    grid_options(p)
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


def sensitivity_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--harmonics", type=positive_int, default=5, metavar="H", help="harmonics of the running speed kept")
    p.add_argument(
        "--only",
        nargs="+",
        choices=SENSITIVITY_PARAMETERS,
        metavar="PARAMETER",
        help=f"run only these parameters' variants ({', '.join(SENSITIVITY_PARAMETERS)}) (default: all)",
    )


def map_options(p: argparse.ArgumentParser) -> None:
    grid_options(p)
    p.add_argument("--force", type=positive_float, metavar="N", default=D.MAP_FORCE_N, help="disturbance force on Disk 2, N")
    p.add_argument("--duration", type=positive_float, metavar="S", default=D.MAP_DURATION_S, help="disturbance duration, s")
    p.add_argument(
        "--observe", type=positive_float, metavar="S", default=D.MAP_OBSERVE_S, help="time watched after the disturbance, s"
    )
    p.add_argument("--workers", type=positive_int, metavar="N", help="worker processes (default: one per core)")


def recover_options(p: argparse.ArgumentParser) -> None:
    case_option(p)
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
    allow_other_rig(p, "--guess")


def schedules_options(p: argparse.ArgumentParser) -> None:
    case_option(p)
    p.add_argument(
        "--strokes-mm",
        type=positive_float,
        nargs="+",
        metavar="MM",
        default=D.STROKE_SCAN_MM,
        help="TDB radial strokes for the follow schedules, mm",
    )


def reduction_replay_options(p: argparse.ArgumentParser) -> None:
    case_option(p)
    p.add_argument(
        "--trajectory", required=True, metavar="FILE", help="input trajectory from the case's OCP start (CSV, MAT or NPZ)"
    )
    allow_other_rig(p, "--trajectory")
    p.add_argument(
        "--cutoffs-rad-s",
        type=positive_float,
        nargs="+",
        metavar="RAD_S",
        default=D.REDUCTION_CUTOFFS_RAD_S,
        help="mode cutoffs of the reduced rotors, rad/s",
    )


def sweep_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", help=f"sweep SPEC: {names_help('sweep SPEC')} (analysis/sweep_specs), or a TOML file")
    dask_options(p)


def atlas_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("table", help="a sweep results table (CSV)")


def convert_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="a time series or input trajectory (CSV, MAT or NPZ)")
    p.add_argument(
        "--to", nargs="+", choices=("csv", "mat", "npz"), default=["csv", "mat"], metavar="FORMAT", help="csv, mat or npz"
    )


def robustness_options(p: argparse.ArgumentParser) -> None:
    case_option(p)
    p.add_argument("--samples", type=positive_int, metavar="N", default=D.ROBUSTNESS_SAMPLES, help="number of perturbed samples")
    p.add_argument("--seed", type=nonnegative_int, default=D.ROBUSTNESS_SEED, help="random seed")
    p.add_argument("--trajectory", metavar="FILE", help="the exported optimal inputs (default: from --recovery-dir)")
    allow_other_rig(p, "--trajectory")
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
    dask_options(p)


def results_options(p: argparse.ArgumentParser) -> None:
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
