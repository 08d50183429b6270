"""The contact-free orbit of a given unbalance, and how close it runs to the TDB clearance.

A rotor in rub can be brought back only to a contact-free orbit that exists
and is stable. For a plant and an unbalance, :func:`free_orbit_margin` solves
the synchronous orbit with the contact left out (harmonic balance,
:class:`relev.model.orbits.balance.OrbitProblem`) and gives its largest
rotor-to-ring distance at each TDB as a fraction of the clearance. Below 1
the orbit runs free, and its Floquet multipliers say whether it is stable;
at 1 or above the synchronous orbit this finds (Newton's method from the
linear response) would pass a ring: there is no contact-free orbit to
return to, and a recovery strategy that hands the rotor back to its own
loop cannot succeed.

Examples
--------
>>> from relev.model.simulation.assembly import load_models
>>> from relev.model.unbalance import Unbalance
>>> rig, _, sm = load_models()
>>> names = [d.name for d in rig.disks]
>>> ub = Unbalance.on_disks(rig, dict.fromkeys(names, 22e-3), dict(zip(names, (10.0, 0.0, -10.0))))
>>> m = free_orbit_margin(sm, ub, 1170.0, stability=False)
>>> m.exists, round(m.ratio, 2)
(True, 0.75)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from relev.model.orbits.balance import OrbitProblem
from relev.model.orbits.floquet import floquet
from relev.model.simulation.assembly import SimModel
from relev.model.unbalance import Unbalance


@dataclass(frozen=True)
class FreeOrbitMargin:
    """The contact-free orbit at ``speed_rad_s`` of one plant and unbalance."""

    speed_rad_s: float
    converged: bool
    radius_over_clearance: tuple[float, ...]
    """Per TDB: the orbit's largest rotor-to-ring distance over the clearance (NaN if unconverged)."""
    stable: bool | None
    """From the Floquet multipliers; None where they were not computed (unconverged, touching, or not asked)."""
    max_multiplier: float | None

    @property
    def ratio(self) -> float:
        """The largest of :attr:`radius_over_clearance`: the TDB the orbit runs closest to."""
        return float(np.max(self.radius_over_clearance))

    @property
    def exists(self) -> bool:
        """A contact-free orbit exists (converged, clear of every ring, and not known to be unstable)."""
        return self.converged and self.ratio < 1.0 and self.stable is not False

    def to_dict(self) -> dict[str, Any]:
        return {
            "converged": self.converged,
            "radius_over_clearance": list(self.radius_over_clearance),
            "ratio": self.ratio,
            "exists": self.exists,
            "stable": self.stable,
            "max_multiplier": self.max_multiplier,
        }


def free_orbit_margin(
    sm: SimModel, unbalance: Unbalance, speed_rad_s: float, harmonics: int = 5, stability: bool = True
) -> FreeOrbitMargin:
    """The contact-free orbit of ``unbalance`` on ``sm`` at ``speed_rad_s`` (rad/s).

    The orbit is solved with the contact left out, so that one touching the
    rings still converges and reports its ratio above 1. With ``stability``
    the Floquet multipliers of an orbit clear of the rings are computed
    (about 0.4 s at 5 harmonics).
    """
    problem = OrbitProblem(sm, harmonics, unbalance=unbalance)
    problem.contact_softening = 0.0
    orbit = problem.solve(speed_rad_s, 1.0)
    n = len(sm.tdb_names)
    if not orbit.converged:
        return FreeOrbitMargin(float(speed_rad_s), False, (float("nan"),) * n, None, None)
    ratios = tuple(float(r) for r in orbit.tdb_radius_m() / sm.rig.tdb.clearance_m)
    stable = multiplier = None
    if stability and max(ratios) < 1.0:
        f = floquet(orbit)
        stable, multiplier = bool(f["stable"]), float(f["max_multiplier"])
    return FreeOrbitMargin(float(speed_rad_s), True, ratios, stable, multiplier)
