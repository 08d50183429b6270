"""The simulator on a modally reduced rotor, from a state of the full one.

``build_sim_model(rig, reduced)`` runs the simulator's own AMB, contact, TDB
and piston models on a :class:`relev.model.reduction.ReducedRotor`. Started from a
full-model state projected onto the reduced basis, it isolates what the
rotor reduction alone changes in a run: the recovery job replays each
optimal trajectory on the OCP's rotor this way as well as on the full one.

Examples
--------
>>> from relev.model.reduction import reduce_rotor
>>> from relev.model.simulation.assembly import build_sim_model, load_models
>>> from relev.model.simulation.inputs import SimSetup, SpeedProfile
>>> from relev.model.simulation.runner import SimOptions, simulate
>>> from relev.model.unbalance import Unbalance
>>> rig, rotor, sm = load_models()
>>> ub = Unbalance.on_disks(rig, {"disk2": 2e-3})
>>> run = simulate(sm, SimSetup(0.01, SpeedProfile.constant(900.0), ub, True), SimOptions(progress=False))
>>> red = reduce_rotor(rotor, rig, 3000.0)
>>> st = reduced_state(run.final_state, red)
>>> st.q.shape == (red.n_dof + 2 * sm.n_tdb,)
True
"""

from __future__ import annotations

import numpy as np

from relev.model.reduction import ReducedRotor
from relev.model.simulation.state import SimState


def reduced_state(state: SimState, reduced: ReducedRotor) -> SimState:
    """``state`` of the full-rotor simulator in the coordinates of the
    simulator on ``reduced``: the rotor part projected (``T' M q``), the TDB
    masses, controller, currents and pistons carried over."""
    n_full = reduced.full.n_dof
    out = state.copy()
    for name in ("q", "v", "a"):
        full = np.asarray(getattr(state, name))
        setattr(out, name, np.concatenate([reduced.project(full[:n_full]), full[n_full:]]))
    return out


__all__ = ["reduced_state"]
