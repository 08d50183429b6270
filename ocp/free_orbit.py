"""Which robustness samples can be recovered at all: the contact-free orbit each one returns to.

A sample's plant and unbalance set its contact-free orbit
(:func:`relev.model.orbits.margin.free_orbit_margin`). Where that orbit runs
close to a ring, or does not exist, a rub is hard or impossible to leave for
good, whatever the strategy. A robustness study therefore records, per
sample in rub, the orbit's ratio of radius to clearance, and gives each
strategy's success in bands of it (:func:`rates_by_margin`): a strategy
that fails where the plant leaves no room is told apart from one that fails
where it does.

Examples
--------
>>> rows = [
...     {"rub": True, "free_orbit_ratio": 0.7, "a_success": True, "a_peak_N": 900.0},
...     {"rub": True, "free_orbit_ratio": 0.97, "a_success": False, "a_peak_N": 1200.0},
...     {"rub": True, "free_orbit_ratio": None, "a_success": False, "a_peak_N": 1500.0},
... ]
>>> {k: v["a"]["successes"] for k, v in rates_by_margin(rows, ["a"]).items()}
{'below 0.90': 1, '0.90 to 0.95': 0, '0.95 or more, or none': 0}
"""

from __future__ import annotations

from typing import Any

from relev.model.orbits.margin import free_orbit_margin
from relev.model.simulation.assembly import SimModel
from relev.model.unbalance import Unbalance
from relev.ocp.perturbation import success_rates

MARGIN_EDGES = (0.90, 0.95)
"""Band edges of the contact-free orbit's ratio of radius to clearance."""


def margin_band(ratio: float | None) -> str:
    """The band of a ratio; a sample with no contact-free orbit (``None``) falls in the last."""
    lo, hi = MARGIN_EDGES
    if ratio is not None and ratio < lo:
        return f"below {lo:.2f}"
    if ratio is not None and ratio < hi:
        return f"{lo:.2f} to {hi:.2f}"
    return f"{hi:.2f} or more, or none"


def sample_margin(sm: SimModel, unbalance: Unbalance, speed_rad_s: float) -> dict[str, Any]:
    """The row entries of one sample: ``free_orbit_ratio`` (None where no
    contact-free orbit exists or it is unstable) and ``free_orbit``, the whole
    :class:`relev.model.orbits.margin.FreeOrbitMargin`."""
    m = free_orbit_margin(sm, unbalance, speed_rad_s)
    return {"free_orbit_ratio": m.ratio if m.exists else None, "free_orbit": m.to_dict()}


def rates_by_margin(rows: list[dict[str, Any]], strategies: list[str]) -> dict[str, dict[str, dict[str, Any]]]:
    """Each strategy's success (:func:`relev.ocp.perturbation.success_rates`)
    over the samples in rub of each band, for rows that carry the margin
    (none: a study whose rows predate it gives no bands)."""
    rub = [r for r in rows if r["rub"] and "free_orbit_ratio" in r]
    if not rub:
        return {}
    bands = [margin_band(x) for x in (0.0, MARGIN_EDGES[0], None)]
    return {b: success_rates([r for r in rub if margin_band(r["free_orbit_ratio"]) == b], strategies) for b in bands}
