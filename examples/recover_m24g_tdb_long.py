"""The 24 g case with the TDBs alone over 21 revolutions, warm-started from a TDB schedule.

The follow-the-rotor initial guess cannot free the 24 g rotor with the TDBs
alone; some TDB-only schedules do, in the simulator: the pistons circling
the full stroke synchronously with the rotor (relev.analysis.tdb_schedules).
The fastest of them, run from the OCP's start and exported as a trajectory,
is the initial guess and the warm start of the solve: what ``relev schedules
--case m24g_tdb`` and then ``relev recover --case m24g_tdb_long --guess
FILE`` do (recover_case.py), an hour-scale job. ``--quick`` (under a minute)
runs 48 of the 442 schedules, then a smoke run of the solve: a 2-revolution
grid with IPOPT capped at 10 iterations a stage, far too few for this case,
so it shows the unconverged path: reported, nothing exported::

    python examples/recover_m24g_tdb_long.py [--quick] [--out DIR]
"""

from __future__ import annotations

from pathlib import Path

from recover_case import SMOKE_QUICK, main

from relev.analysis.tdb_schedule import schedule_family
from relev.analysis.tdb_schedules import run_schedules
from relev.model.rig import Rig
from relev.model.simulation.assembly import SimModel
from relev.model.trajectory import InputTrajectory
from relev.ocp.case import Case
from relev.ocp.start import case_rub

# quick: both TDBs, and the most loaded alone, circling for 3 revolutions and handing the
# clearance back over 10, the phase ahead of the rotor's in steps of 15 deg
QUICK_FAMILY = {"follow_revolutions": (), "hold_revolutions": (3,), "ramp_revolutions": (10,), "phase_step_deg": 15.0}


def fastest_schedule(case: Case, rig: Rig, sm: SimModel, quick: bool, out: Path) -> InputTrajectory | None:
    """The fastest-recovering stroke schedule from the case's OCP start, through a trajectory file (None: none recovers)."""
    rub = case_rub(case, rig, sm)  # the state the OCP starts from
    family = schedule_family(sm.tdb_names, rub.loaded_tdb, **(QUICK_FAMILY if quick else {}))
    study = run_schedules(sm, rub.state, case.unbalance.unbalance(rig), case.speed_rad_s, family)
    best = study.fastest_recovery()
    if best is None:  # few schedules free this rotor, and which ones moves with the rounding
        print(f"case {case.name}: none of the {len(family)} TDB schedules frees the rotor: no warm start, no solve")
        return None
    print(f"{len(study.recovered)} of {len(family)} schedules recover; the warm start: {best.schedule.label}")
    # as relev schedules writes it and relev recover --guess reads it: time origin at the OCP start
    files = study.trajectory(best, sm, {"case": case.name}).write(out / "fastest_stroke_recovery", rig, ("npz",))
    return InputTrajectory.read(files[0], rig)


if __name__ == "__main__":
    main("m24g_tdb_long", SMOKE_QUICK, seed=fastest_schedule)
