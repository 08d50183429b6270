"""Accuracy of the modally reduced rotor against the full FE model.

Three checks, each on the same analysis code run on both models:

* natural frequencies below ``w_max`` of the rotor on its AMBs (equivalent
  coefficients and designed loop), at standstill and top speed;
* the same with both TDBs engaged (a stiff linear contact spring at each TDB
  station), which is where truncated models without static correction fail;
* the steady unbalance response at the TDB stations over speed.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> rig = load_rig()
>>> rep = reduction_report(build_rotor(rig), rig, speeds_rad_s=[0.0], response_speeds=[500.0, 900.0])
>>> rep["frequency_error_max"] < 0.005
True
"""

from __future__ import annotations

from typing import Any

import numpy as np

from relev.analysis.unbalance_response import figure2_cases, unbalance_response
from relev.model.linear_system import LinearSystem, controlled_system, equivalent_bearing_system
from relev.model.reduction import ReducedRotor, reduce_rotor
from relev.model.rig import Rig
from relev.model.rotor import RotorModel

OSCILLATORY_ZETA = 0.9


def engaged_contact_stiffness_n_m(rig: Rig, force_n: float = 1600.0) -> float:
    """Series stiffness of the Hertz contact (tangent at ``force_n``) and TDB support."""
    from relev.model.contact import HertzLaw

    k_h = HertzLaw.for_rig(rig).tangent_stiffness(force_n)
    k_s = rig.tdb.support_stiffness_n_m
    return 1.0 / (1.0 / k_h + 1.0 / k_s)


def _with_tdb_springs(rotor: Any, rig: Rig, k: float) -> Any:
    """A copy of ``rotor`` whose stiffness includes springs ``k`` at every TDB station."""
    add = sum(rotor.translation_map(f"tdb_{t.name}").T @ rotor.translation_map(f"tdb_{t.name}") for t in rig.tdb.stations)

    class Engaged:
        def __init__(self, base: Any) -> None:
            self._b = base
            self.K = base.K + k * add

        def __getattr__(self, name: str) -> Any:
            return getattr(self._b, name)

    return Engaged(rotor)


def oscillatory_frequencies(sys: LinearSystem, speed: float, w_max: float) -> np.ndarray:
    ev = np.linalg.eigvals(sys.A(speed))
    ev = ev[(ev.imag > 1.0) & (ev.imag < w_max) & (-ev.real / np.abs(ev) < OSCILLATORY_ZETA)]
    return np.sort(ev.imag)


def _compare(full: np.ndarray, red: np.ndarray) -> dict[str, Any]:
    n = min(len(full), len(red))
    err = np.abs(red[:n] / full[:n] - 1.0) if n else np.zeros(0)
    return {
        "full_rad_s": full,
        "reduced_rad_s": red,
        "same_count": len(full) == len(red),
        "max_relative_error": float(err.max()) if n else 0.0,
    }


def reduction_report(
    rotor: RotorModel,
    rig: Rig,
    cutoff_rad_s: float = 6000.0,
    w_max_rad_s: float = 3000.0,
    speeds_rad_s: list[float] | None = None,
    response_speeds: np.ndarray | list[float] | None = None,
    reduced: ReducedRotor | None = None,
) -> dict[str, Any]:
    red = reduced or reduce_rotor(rotor, rig, cutoff_rad_s)
    speeds = speeds_rad_s if speeds_rad_s is not None else [0.0, 3000.0]
    k_eng = engaged_contact_stiffness_n_m(rig)
    checks = {}
    worst = 0.0
    for label, make in (("equivalent", equivalent_bearing_system), ("controller", controlled_system)):
        for engaged in (False, True):
            fr, rr = (rotor, red) if not engaged else (_with_tdb_springs(rotor, rig, k_eng), _with_tdb_springs(red, rig, k_eng))
            for sp in speeds:
                c = _compare(
                    oscillatory_frequencies(make(fr, rig), sp, w_max_rad_s),
                    oscillatory_frequencies(make(rr, rig), sp, w_max_rad_s),
                )
                key = f"{label}{'_tdb_engaged' if engaged else ''}_at_{sp:g}_rad_s"
                checks[key] = c
                worst = max(worst, c["max_relative_error"] if c["same_count"] else float("inf"))
    w = np.asarray(response_speeds if response_speeds is not None else np.linspace(10.0, 3000.0, 300))
    cases = figure2_cases(rig)
    a = unbalance_response(rotor, rig, cases, w)
    b = unbalance_response(red, rig, cases, w)
    resp_err = 0.0
    for c in a.amplitude_m:
        for st in a.amplitude_m[c]:
            resp_err = max(resp_err, float(np.max(np.abs(b.amplitude_m[c][st] / a.amplitude_m[c][st] - 1.0))))
    return {
        "full_dof": rotor.n_dof,
        "reduced_dof": red.n_dof,
        "kept_modes": red.n_modes,
        "static_correction_vectors": red.n_static,
        "cutoff_rad_s": red.cutoff_rad_s,
        "band_rad_s": w_max_rad_s,
        "engaged_contact_stiffness_n_m": k_eng,
        "frequency_checks": checks,
        "frequency_error_max": worst,
        "unbalance_response_error_max": resp_err,
        "response_speeds_rad_s": [float(w.min()), float(w.max()), len(w)],
    }
