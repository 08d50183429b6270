"""The energy balance of a simulated run.

The kernel accumulates every work term with the trapezoidal averages that
make Newmark's discrete energy identity exact, so the balance below checks
the implementation, not the integrator.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from relev.model.contact import HertzLaw
from relev.model.simulation import kernel_layout as KL
from relev.model.simulation.assembly import SimModel
from relev.model.simulation.nonlinear_forces import hertz_energy

if TYPE_CHECKING:
    from relev.model.simulation.state import SimState


def stored_energy(sm: SimModel, st: SimState) -> float:
    """Kinetic plus elastic energy (shaft and TDB supports) of a state."""
    return float(0.5 * st.v @ sm.mass @ st.v + 0.5 * st.q @ sm.stiffness @ st.q)


def energy_audit(
    sm: SimModel, s0: SimState, s1: SimState, acc: np.ndarray, e0: float, law: HertzLaw, audit: str
) -> dict[str, float | str]:
    """The work of each force (J) and, by ``audit``: ``"full"``, the run's balance, input work
    = dissipated + change of stored energy, term by term; ``"sampled"``, the number of recorded
    steps whose energy identity was checked and the largest relative residual among them."""
    works = {
        "unbalance_work_J": acc[KL.E_UNB],
        "disturbance_work_J": acc[KL.E_DIST],
        "amb_work_J": acc[KL.E_AMB],
        "tdb_actuator_work_J": acc[KL.E_PISTON],
        "friction_work_J": acc[KL.E_FRIC],
    }
    out: dict[str, float | str] = {"audit": audit, **{k: float(v) for k, v in works.items()}}
    out["normal_contact_work_J"] = float(acc[KL.E_NORMAL])
    if audit == "sampled":
        out["gravity_work_J"] = float(acc[KL.E_GRAV])
        out["checked_steps"] = int(acc[KL.E_CHECKED])
        out["max_step_relative_residual"] = float(acc[KL.E_STEP_MAX])
    if audit != "full":
        return out
    inputs = {**works, "gravity_work_J": acc[KL.E_GRAV], "circulatory_work_J": acc[KL.E_CIRC]}
    hertz1 = float(hertz_energy(s1.lam, law.a, law.b))
    hertz0 = float(hertz_energy(s0.lam, law.a, law.b))
    e1 = stored_energy(sm, s1) + hertz1
    total_in = float(sum(inputs.values()))
    dissipated = float(acc[KL.E_DISS])
    stored_change = e1 - e0
    residual = total_in - dissipated - stored_change
    gross = float(sum(abs(x) for x in inputs.values())) + abs(dissipated) + 1e-300
    return {
        **out,
        **{k: float(v) for k, v in inputs.items()},
        "input_work_J": total_in,
        "dissipated_J": dissipated,
        "stored_change_J": stored_change,
        "hertz_energy_change_J": hertz1 - hertz0,
        "residual_J": residual,
        "relative_residual": abs(residual) / gross,
        "gross_throughput_J": gross,
    }
