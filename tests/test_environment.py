"""A user's script gets the CLI's numerical environment, whatever it imports first."""

from __future__ import annotations

import json
import subprocess
import sys

SCRIPT = """
import json, sys
{first}
from threadpoolctl import threadpool_info
from relev.model.rig import load_rig
from relev.model.rotor import build_rotor
from relev.model.simulation.assembly import build_sim_model
from relev.model.simulation.inputs import Disturbance, SimSetup, SpeedProfile
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.unbalance import Unbalance

rig = load_rig()
sm = build_sim_model(rig, build_rotor(rig))
ub = Unbalance.on_disks(rig, {{d: 22e-3 for d in ("disk1", "disk2", "disk3")}})
setup = SimSetup(0.05, SpeedProfile.constant(1170.0), ub, True, [Disturbance("disk2", 600.0, 0.01, 0.01, 90.0)])
r = simulate(sm, setup, SimOptions(progress=False))
print(json.dumps({{"threads": [i["num_threads"] for i in threadpool_info()], "q": r.final_state.q.tolist()}}))
"""


def _run(first: str) -> dict:
    out = subprocess.run([sys.executable, "-c", SCRIPT.format(first=first)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_a_script_importing_numpy_first_runs_one_blas_thread_and_the_clis_numbers():
    cli = _run("import relev.cli")
    user = _run("import numpy, scipy.linalg, scipy.sparse")
    assert cli["threads"] and set(cli["threads"]) == {1}
    assert user["threads"] and set(user["threads"]) == {1}
    assert user["q"] == cli["q"]
