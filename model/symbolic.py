"""CasADi symbolic forms of the reduced rotor and of the bearing laws.

These are the building blocks the optimal-control problems use: the same
matrices as :class:`relev.model.reduction.ReducedRotor` (plain arrays), wrapped as
SX functions that can be expanded and differentiated.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> from relev.model.reduction import reduce_rotor
>>> rig = load_rig()
>>> fns = reduced_functions(reduce_rotor(build_rotor(rig), rig), rig)
>>> sorted(fns)
['acceleration', 'amb_force', 'contact_compliance', 'station_maps']
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from relev.model.contact import C0, HertzLaw
from relev.model.rig import Rig


def amb_force_sx(rig: Rig) -> ca.Function:
    """Axis force (eq. 7) ``f(q, i)`` with the current saturated smoothly is left
    to the caller; here ``i`` is used as given (the OCP bounds it)."""
    q = ca.SX.sym("q")
    i = ca.SX.sym("i")
    km, c, i0 = rig.amb.force_coefficient_n_m2_a2, rig.amb.clearance_m, rig.amb.bias_current_a
    f = km * ((i0 + i) ** 2 / (c - q) ** 2 - (i0 - i) ** 2 / (c + q) ** 2)
    return ca.Function("amb_force", [q, i], [f], ["q_m", "i_a"], ["f_n"])


def contact_compliance_sx(law: HertzLaw) -> ca.Function:
    """Penetration ``h(f)`` of the Hertz line contact, for ``f > 0``."""
    f = ca.SX.sym("f")
    h = law.a * f * (C0 + ca.log(law.b / f))
    return ca.Function("contact_compliance", [f], [h], ["f_n"], ["penetration_m"])


def reduced_functions(red: object, rig: Rig, contact_form: str = "standard") -> dict[str, ca.Function]:
    """CasADi functions of a reduced rotor.

    ``acceleration(q, v, f, Omega)`` solves the rotor equation for ``q''``
    given generalised forces ``f``; ``station_maps`` returns the stacked
    ``(u, v)`` maps of the AMB and TDB stations.
    """
    n = red.n_dof  # type: ignore[attr-defined]
    m = np.asarray(red.M)  # type: ignore[attr-defined]
    minv = np.linalg.inv(m)
    k = np.asarray(red.K)  # type: ignore[attr-defined]
    c = np.asarray(red.C)  # type: ignore[attr-defined]
    g = np.asarray(red.G)  # type: ignore[attr-defined]
    kc = np.asarray(red.circulatory())  # type: ignore[attr-defined]
    q = ca.SX.sym("q", n)
    v = ca.SX.sym("v", n)
    f = ca.SX.sym("f", n)
    w = ca.SX.sym("omega")
    acc = ca.mtimes(ca.DM(minv), f - ca.mtimes(ca.DM(c) + w * ca.DM(g), v) - ca.mtimes(ca.DM(k) + w * ca.DM(kc), q))
    stations = [f"amb_{s.name}" for s in rig.amb.stations] + [f"tdb_{s.name}" for s in rig.tdb.stations]
    maps = np.vstack([red.translation_map(s) for s in stations])  # type: ignore[attr-defined]
    return {
        "acceleration": ca.Function("acceleration", [q, v, f, w], [acc], ["q", "v", "f", "omega_rad_s"], ["a"]),
        "station_maps": ca.Function("station_maps", [q], [ca.mtimes(ca.DM(maps), q)], ["q"], ["uv"]),
        "amb_force": amb_force_sx(rig),
        "contact_compliance": contact_compliance_sx(HertzLaw.for_rig(rig, contact_form)),
    }
