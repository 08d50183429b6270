"""The commands' defaults and the plan of ``relev results``.

Plain constants, no imports: the parser (:mod:`relev.cli`), the commands'
functions (``relev.*_commands``) and the results pipeline
(:mod:`relev.results`) share them without loading anything numerical.
"""

from __future__ import annotations

# --- options shared by the parser and the run_* functions -------------------

CAMPBELL_MAX_SPEED_RAD_S = 3000.0
REDUCE_CUTOFF_RAD_S = 6000.0

MAP_SPEEDS_RAD_S = (850.0, 1150.0, 25.0)
"""``relev map --speeds FROM TO STEP``."""
MAP_MASSES_G = [7.5, 10.0, 12.0, 13.5, 15.0, 17.0, 20.0, 23.0]
MAP_FORCE_N = 600.0
MAP_DURATION_S = 0.1
MAP_OBSERVE_S = 1.0

REDUCTION_CUTOFFS_RAD_S = [3000.0, 6000.0, 12000.0, 30000.0, 60000.0, 100000.0]
"""The cutoffs of ``relev reduction-replay``: the OCP's default 3000 rad/s up to
the time scale of an impact (40-60 us), where the contact peaks converge."""

STROKE_SCAN_MM = [0.1, 0.125, 0.15, 0.2]
"""The TDB strokes (mm) of ``relev schedules``' follow scan: the rig's 0.1 mm and up to twice it."""

ROBUSTNESS_SAMPLES = 200
ROBUSTNESS_SEED = 0
ROBUSTNESS_STEP_S = 1e-5
ROBUSTNESS_RECOVERY_DIR = "out/recover"  # where relev recover writes by default

# --- relev results ----------------------------------------------------------

RESULT_PARTS = (
    "amb",
    "campbell",
    "bode",
    "reduce",
    "scenarios",
    "map",
    "orbits",
    "schedules",
    "recover",
    "reduction_replay",
    "atlas",
    "robustness",
)
RESULT_SCENARIOS = ("fig3", "fig4", "fig5", "fig6", "fig7")
# the map of the results: wider than relev map's default
RESULT_MAP_SPEEDS_RAD_S = (850.0, 1300.0, 25.0)
RESULT_MAP_MASSES_G = [7.5, 10, 12.5, 15, 17.5, 20, 22.5, 25]
# the periodic-orbit map of the results: the same masses, a finer and wider speed grid
RESULT_ORBIT_SPEEDS_RAD_S = (740.0, 1300.0, 20.0)
# case -> re-planned samples: each is one OCP solve (10 min or more with the contact window,
# and none of those tried converged within its wall-time cap), so the arm is off; a case
# without a committed optimum runs the release-and-hold and the paper's strategies only
ROBUSTNESS_CASES = {"m22g": 0, "m24g": 0}
# case -> samples of a study with each perturbation alone (the case the strategy misses on)
ROBUSTNESS_ALONE = {"m24g": 40}
ROBUSTNESS_KINDS = ("mass", "phase", "start", "friction", "amb", "stiffness", "noise")
# each with the inputs its case file gives (a TDB-only run is a case of its own)
RESULT_CASES = ("m22g", "m24g", "m24g_tdb", "m22g_tdb", "m13p5g")
# the TDB-only cases: TDB schedules beyond the paper's from their OCP start
SCHEDULE_CASES = ("m22g_tdb", "m24g_tdb")
# cases solved from a trajectory the schedules part writes (file under the results root):
# the follow-the-rotor guess cannot free the 24 g rotor with the TDBs alone
RESULT_GUESSED_CASES = {"m24g_tdb_long": "schedules/m24g_tdb/fastest_stroke_recovery.npz"}
# cases that may have nothing to recover (their unbalance may not rub): a note instead
RESULT_MAYBE_NOTHING_CASES = ("p7p5g", "p10g")
