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


def energy_audit(sm: SimModel, s0: SimState, s1: SimState, acc: np.ndarray, e0: float, law: HertzLaw) -> dict[str, float]:
    """Input work = dissipated + change of stored energy, term by term (J)."""
    hertz1 = float(hertz_energy(s1.lam, law.a, law.b))
    hertz0 = float(hertz_energy(s0.lam, law.a, law.b))
    e1 = stored_energy(sm, s1) + hertz1
    inputs = {
        "unbalance_work_J": acc[KL.E_UNB],
        "disturbance_work_J": acc[KL.E_DIST],
        "gravity_work_J": acc[KL.E_GRAV],
        "amb_work_J": acc[KL.E_AMB],
        "tdb_actuator_work_J": acc[KL.E_PISTON],
        "friction_work_J": acc[KL.E_FRIC],
        "circulatory_work_J": acc[KL.E_CIRC],
    }
    total_in = float(sum(inputs.values()))
    dissipated = float(acc[KL.E_DISS])
    stored_change = e1 - e0
    residual = total_in - dissipated - stored_change
    gross = float(sum(abs(x) for x in inputs.values())) + abs(dissipated) + 1e-300
    return {
        **{k: float(v) for k, v in inputs.items()},
        "input_work_J": total_in,
        "dissipated_J": dissipated,
        "stored_change_J": stored_change,
        "hertz_energy_change_J": hertz1 - hertz0,
        "normal_contact_work_J": float(acc[KL.E_NORMAL]),
        "residual_J": residual,
        "relative_residual": abs(residual) / gross,
        "gross_throughput_J": gross,
    }
