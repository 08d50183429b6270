"""Wall time per simulated second: relev's fig7 beside ROSS 2.3's ``run_rubbing`` on the same rotor.

Run: ``python benchmarks/ross_rubbing.py [--repeats N] [--duration S] [--ross-tdb A|B] [--json]``
from a venv that holds both relev and ROSS (not the dev venv, which has no ROSS)::

    python3.11 -m venv .venv-ross
    .venv-ross/bin/pip install -c constraints.txt -e .
    .venv-ross/bin/pip install -c constraints.txt -r benchmarks/ross-requirements.txt
    .venv-ross/bin/python benchmarks/ross_rubbing.py

The constraints hold for ROSS: every package in ``constraints.txt`` keeps its
version. ROSS 2.3.0 asks for ``plotly>=4.7`` with no upper bound, and with
plotly 7 ``import ross`` fails (its theme names the removed
``scattermapbox``), so ``ross-requirements.txt`` pins plotly 6.9.0. ROSS's
dependency ``ccp-performance`` prints a REFPROP warning on import; it is
swallowed here.

Both tools run the same simulated time (``--duration``, default 0.5 s) at
the same step, 1e-5 s, alternated ``--repeats`` times in one process. The
JIT compile (numba in both) is kept out of the medians and timed apart:
ROSS's Newmark step compiles in a 2 ms warm-up run, and each tool then runs
once at the full duration before the timed repeats (relev's kernel comes
from numba's on-disk cache when it is there). The figures are:

* relev: ``run_scenario(fig7 cut to --duration, SimOptions(progress=False))``,
  ROSS's fixed 1e-5 s step (full FE model, energy audit on, every 10th step
  recorded), timed around the call (model assembly, initial orbit,
  stepping, channels) and, as ``benchmarks/simulator.py`` reports it, the
  stepping loop alone (``SimResult.wall_time_s``);
* ROSS: ``Rotor.run_rubbing(..., model_reduction={"num_modes": 12})``
  timed around the call (force table, pseudo-modal basis, Newmark loop,
  expansion of every step back to the physical coordinates, results object).

The ratio ROSS/relev is taken on the whole-call figures. Each repeat then
runs the whole of fig7 (its blow, rub and strategies) with ``relev simulate``'s defaults
(``SimOptions.adaptive()``: 5e-6 s at impacts, 1.5e-5 s in a sustained rub,
4e-5 s clear of contact, the sampled energy audit), with the fixed 1e-5 s
step (full audit), and with the adaptive
scheme's free step replaced by ``--free-step`` and its rub step by
``--rub-step``; ROSS's cost per simulated
second does not depend on contact, so its opening figure stands for the
whole run, and the first of these rows is the CLI's ratio to ROSS. fig7
ends contact-free or in full rub at rounding level, and a rub costs more
steps, so ``--members`` runs from initial states perturbed at 1e-12 are
timed and reported by outcome, at the CLI defaults and with the
``--rub-step`` rub step. Every ratio is the median
over the repeats of ROSS's figure over relev's in the same repeat, so that a
drift of the machine's speed between the two tools' runs cancels.

The peak and the mean over the last 20 % of the run of each tool's contact
force, and the peak rotor radius at both TDB stations (peak and over the last
20 %), are printed as a sanity check that both solved the same kind of problem, not as an
accuracy claim.

The ROSS model, built from the rig file with ROSS's own element classes:

* shaft: ``ShaftElement`` (Timoshenko, Cowper shear coefficient, rotary
  inertia, gyroscopic), 30 mm solid, on relev's mesh (``mesh_nodes``: the
  same 43 nodes and 42 elements, every station on a node), material
  ``Material(rho=8000, E=193e9, Poisson=0.29)``; ``beta`` = the rig's
  Kelvin-Voigt coefficient 4e-7 s;
* the seven rigid bodies of the rig (three disks, two lamination stacks, two
  TDB sleeves) as ``DiskElement`` with the rig's mass, polar and diametral
  inertia at the same nodes as relev lumps them;
* ``BearingElement`` at AMB-A and AMB-B, isotropic, ``kxx = kyy =
  amb.equivalent_stiffness_n_m`` (6e5 N/m), ``cxx = cyy =
  amb.equivalent_damping_n_s_m`` (1760 N s/m), no cross terms;
* fig7's speed (1170 rad/s, constant) and unbalance (24 g at 35 mm on each
  disk, phases +10/0/-10 deg, relev's phase convention, which is ROSS's);
* the rub at one TDB station (``--ross-tdb``, default B, where fig7's rub
  settles): ``run_rubbing`` acts on the first node of the shaft element ``n``,
  so ``n`` is the element that starts at the TDB node; ``distance`` = the rig's
  TDB clearance 0.4 mm; ``contact_stiffness`` = the series stiffness of the
  rig's Hertz contact (tangent at 1600 N) and TDB support,
  ``relev.analysis.reduction_check.engaged_contact_stiffness_n_m``
  (5.6e7 N/m); ``contact_damping`` = the TDB support damping 2450 N s/m;
  ``friction_coeff`` = 0.15;
* ``model_reduction={"num_modes": 12}``: ROSS's pseudo-modal method, the 12
  lowest undamped modes of ``eigh(K, M)`` at the run speed (bearings
  included, their cross terms dropped, no gyroscopics).

Modelling differences (each makes the two runs different problems; the
comparison is of cost per simulated second, not of answers):

* AMBs: ROSS has linear springs and dampers; relev has the nonlinear
  two-coil force law on the +-45 deg axes, the digital PID + lead + sensor
  filter controller with integral action, the 250 Hz actuator and current
  saturation.
* Contact: ROSS's law is a linear penalty ``k (r - c)`` along the radius,
  ``-c_d v`` on the whole node velocity and Coulomb friction with ROSS's sign
  rule at the shaft radius (15 mm), evaluated from the previous step's state
  (explicit); relev solves the Hertz line-contact law (paper eq. 10) through
  a 0.5 kg TDB ring on its support spring and damper, with piezo pistons,
  friction regularised over 1 mm/s at the sleeve radius, implicitly with
  Newton at every step, at both TDBs. ``run_rubbing`` takes one shaft
  element, so ROSS has no contact at the other TDB.
* Gravity: relev applies it (its integral action holds the AMB stations at
  zero mean); ``run_rubbing`` builds its own force table from the unbalance
  alone and takes no extra force, so ROSS runs without gravity.
* Start: relev starts on the steady contact-free orbit of the linearised
  loop; ROSS's Newmark starts at rest with the full unbalance applied at t = 0,
  so its first tens of milliseconds are a start-up transient.
* Model size: relev's default is the full FE model (4 coordinates per node,
  172, plus the TDB rings and controller states); ROSS has 6 coordinates
  per node (258, with axial and torsional ones) reduced to 12 modal
  coordinates. The 12 lowest modes of ROSS's 6-DOF model include the rigid
  axial and torsional modes (zero frequency) and the first torsional one, so
  only 9 of the 12 are lateral (printed at run time).
* Material damping: ROSS puts ``beta K`` in the stationary frame; relev puts
  it in the rotating frame, with the circulatory term ``-Omega beta K J``.
* Output: relev records every 10th step and audits energy; ROSS keeps every
  step's full physical state (and its rub force table).
* fig7's events (disturbance at 1.2 s, TDB follow from 1.7 s, synchronous
  AMB currents from 1.8 s) lie after any duration accepted here, so the relev
  run is the unbalance-only opening of fig7.

relev's ``import`` limits BLAS to one thread for the whole process, so both
tools run single-threaded BLAS.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import io
import itertools
import json
import os
import statistics
import sys
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from relev.analysis.ensemble import EnsembleOptions, perturbed
from relev.analysis.reduction_check import engaged_contact_stiffness_n_m
from relev.analysis.scenario import Scenario, load_scenario
from relev.analysis.scenario_run import run_scenario
from relev.model.rig import Rig, load_rig
from relev.model.rotor import RotorModel, build_rotor, mesh_nodes
from relev.model.simulation.assembly import build_sim_model
from relev.model.simulation.runner import SimOptions
from relev.model.simulation.state import SimState, initial_state

STEP_S = 1.0e-5
N_MODES = 12
TAIL_FRACTION = 0.2
WARMUP_S = 0.002
MAX_DURATION_S = 1.0


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Send file descriptor 1 to /dev/null, C-level writes included."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        with contextlib.redirect_stdout(io.StringIO()):
            yield
    finally:
        sys.stdout.flush()
        ctypes.CDLL(None).fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def import_ross() -> Any:
    """``import ross`` without the REFPROP notices of its dependency ``ccp-performance``."""
    with quiet_stdout(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import ross
    return ross


@dataclass
class RossCase:
    """The ROSS rotor and the arguments of ``run_rubbing`` equivalent to fig7."""

    rotor: Any
    rub_element: int
    rub_node: int
    tdb: str
    tdb_nodes: dict[str, int]
    unbalance_nodes: list[int]
    unbalance_kg_m: list[float]
    unbalance_phase_rad: list[float]
    speed_rad_s: float
    clearance_m: float
    contact_stiffness_n_m: float
    contact_damping_n_s_m: float
    friction: float

    def modal_basis(self) -> list[dict[str, Any]]:
        """The retained pseudo-modal vectors: undamped frequency and the motion holding most of their kinetic energy."""
        ross = import_ross()
        mr = ross.model_reduction.ModelReduction(
            rotor=self.rotor, speed=self.speed_rad_s, method="pseudomodal", num_modes=N_MODES
        )
        t = mr.transf_matrix
        mass = self.rotor.M()
        k = np.diag(t.T @ self.rotor.K(self.speed_rad_s) @ t)
        m = np.diag(t.T @ mass @ t)
        nd = self.rotor.number_dof
        # ROSS's local coordinates: x, y, z, alpha (about x), beta (about y), theta (torsion)
        groups = {"lateral x-z": (0, 4), "lateral y-z": (1, 3), "axial": (2,), "torsion": (5,)}
        out = []
        for j in range(t.shape[1]):
            energy = {}
            for name, local in groups.items():
                dofs = np.sort(np.concatenate([np.arange(c, self.rotor.ndof, nd) for c in local]))
                v = t[dofs, j]
                energy[name] = float(v @ mass[np.ix_(dofs, dofs)] @ v)
            out.append({"frequency_rad_s": float(np.sqrt(max(k[j] / m[j], 0.0))), "motion": max(energy, key=energy.get)})
        return out


def build_ross_case(rig: Rig, rotor: RotorModel, sc: Scenario, tdb: str) -> RossCase:
    """ROSS's model of the rig on relev's mesh, with fig7's speed and unbalance."""
    ross = import_ross()
    if len(rig.sections) != 1:
        raise ValueError("this benchmark builds a uniform shaft; the rig has several sections")
    speeds = set(sc.speed.speeds_rad_s)
    if len(speeds) != 1:
        raise ValueError(f"scenario {sc.name} is not at constant speed")
    nodes = mesh_nodes(rig)
    if not np.allclose(nodes, rotor.nodes_m):
        raise ValueError("relev's rotor is not on the rig's default mesh")
    mat = ross.Material(
        name="rig_shaft", rho=rig.material.density_kg_m3, E=rig.material.youngs_modulus_pa, Poisson=rig.material.poisson_ratio
    )
    sec = rig.sections[0]
    shaft = [
        ross.ShaftElement(
            L=float(b - a),
            idl=sec.inner_diameter_m,
            odl=sec.outer_diameter_m,
            material=mat,
            n=i,
            shear_effects=True,
            rotary_inertia=True,
            gyroscopic=True,
            beta=rig.internal_damping_s,
        )
        for i, (a, b) in enumerate(itertools.pairwise(nodes))
    ]
    bodies = [
        ross.DiskElement(n=rotor.body_nodes[b.name], m=b.mass_kg, Id=b.diametral_kg_m2, Ip=b.polar_kg_m2, tag=b.name)
        for b in rig.bodies
    ]
    bearings = [
        ross.BearingElement(
            n=rotor.station_nodes[f"amb_{s.name}"],
            kxx=rig.amb.equivalent_stiffness_n_m,
            cxx=rig.amb.equivalent_damping_n_s_m,
            tag=f"amb_{s.name}",
        )
        for s in rig.amb.stations
    ]
    with contextlib.redirect_stdout(io.StringIO()):
        ross_rotor = ross.Rotor(shaft, bodies, bearings)
    tdb_nodes = {s.name: rotor.station_nodes[f"tdb_{s.name}"] for s in rig.tdb.stations}
    rub_node = tdb_nodes[tdb]
    rub_element = next(e.n for e in ross_rotor.shaft_elements if e.n_l == rub_node)
    ub = sc.unbalance(rig)
    return RossCase(
        rotor=ross_rotor,
        rub_element=rub_element,
        rub_node=rub_node,
        tdb=tdb,
        tdb_nodes=tdb_nodes,
        unbalance_nodes=[rotor.station_nodes[d] for d in ub.disks],
        unbalance_kg_m=[m * ub.radius_m for m in ub.masses_kg],
        unbalance_phase_rad=list(ub.phases_rad),
        speed_rad_s=float(next(iter(speeds))),
        clearance_m=rig.tdb.clearance_m,
        contact_stiffness_n_m=engaged_contact_stiffness_n_m(rig),
        contact_damping_n_s_m=rig.tdb.support_damping_n_s_m,
        friction=rig.tdb.friction_coefficient,
    )


def tail_mean(x: np.ndarray) -> float:
    return float(np.mean(x[int(len(x) * (1.0 - TAIL_FRACTION)) :]))


def run_ross(case: RossCase, duration_s: float) -> tuple[float, dict[str, Any]]:
    """One ``run_rubbing``: whole-call wall time and contact figures.

    The contact force is the normal penalty force ``k (r - c)`` on ROSS's
    displacement output at the rub node (its damping and friction parts are
    left out).
    """
    t = STEP_S * np.arange(round(duration_s / STEP_S) + 1)
    with contextlib.redirect_stdout(io.StringIO()):
        t0 = time.perf_counter()
        res = case.rotor.run_rubbing(
            n=case.rub_element,
            distance=case.clearance_m,
            contact_stiffness=case.contact_stiffness_n_m,
            contact_damping=case.contact_damping_n_s_m,
            friction_coeff=case.friction,
            node=case.unbalance_nodes,
            unbalance_magnitude=case.unbalance_kg_m,
            unbalance_phase=case.unbalance_phase_rad,
            speed=case.speed_rad_s,
            t=t,
            model_reduction={"num_modes": N_MODES},
        )
        wall = time.perf_counter() - t0
    nd = case.rotor.number_dof
    y = res.yout
    radius = {name: np.hypot(y[:, nd * n], y[:, nd * n + 1]) for name, n in case.tdb_nodes.items()}
    force = case.contact_stiffness_n_m * np.maximum(radius[case.tdb] - case.clearance_m, 0.0)
    out = {
        "finite": bool(np.all(np.isfinite(y))),
        "contact_tdb": case.tdb,
        "peak_contact_force_N": float(force.max()),
        "tail_mean_contact_force_N": tail_mean(force),
        "contact_fraction": float(np.mean(force > 0.0)),
        "last_contact_s": float(t[np.nonzero(force)[0][-1]]) if np.any(force > 0.0) else None,
        "peak_rotor_radius_m": {name: float(r.max()) for name, r in radius.items()},
        "tail_max_rotor_radius_m": {name: float(r[int(len(r) * (1.0 - TAIL_FRACTION)) :].max()) for name, r in radius.items()},
    }
    del res, y
    return wall, out


def run_relev(
    sc: Scenario, rig: Rig, rotor: RotorModel, options: SimOptions | None = None, state: SimState | None = None
) -> tuple[float, float, dict[str, Any]]:
    """One fig7 run (a fixed 1e-5 s step unless ``options``; from its contact-free orbit unless
    ``state``): whole-call wall, stepping-loop wall, contact figures and outcome."""
    t0 = time.perf_counter()
    run = run_scenario(sc, rig, rotor, options or SimOptions(progress=False), state=state)
    wall = time.perf_counter() - t0
    r = run.result
    ch = r.channels
    out = {
        "status": r.status,
        "outcome": run.outcome,
        "simulated_s": r.simulated_time_s,
        "steps": r.steps,
        "peak_contact_force_N": {n: s["peak_contact_force_N"] for n, s in r.contact_stats.items()},
        "tail_mean_contact_force_N": {n: tail_mean(ch[f"tdb_{n}_contact_force_N"]) for n in r.contact_stats},
        "contact_fraction": {n: s["contact_fraction"] for n, s in r.contact_stats.items()},
        "last_contact_s": {n: s["last_contact_s"] for n, s in r.contact_stats.items()},
        "peak_rotor_radius_m": {n: float(ch[f"tdb_{n}_rotor_radius_m"].max()) for n in r.contact_stats},
        "tail_max_rotor_radius_m": {
            n: float(ch[f"tdb_{n}_rotor_radius_m"][int(len(ch["time_s"]) * (1.0 - TAIL_FRACTION)) :].max())
            for n in r.contact_stats
        },
    }
    return wall, r.wall_time_s, out


def run_members(sc: Scenario, rig: Rig, rotor: RotorModel, members: int, opt: SimOptions) -> list[dict[str, Any]]:
    """fig7 with ``opt`` from ``members`` initial states perturbed at rounding level
    (:func:`relev.analysis.ensemble.perturbed`, member 0 the nominal), each timed as
    :func:`run_relev` times a run: its wall time per simulated second, steps and outcome."""
    start = initial_state(build_sim_model(rig, rotor), sc.setup(rotor, rig))
    draw = EnsembleOptions(runs=max(members, 1))
    out = []
    for k in range(members):
        wall, _, r = run_relev(sc, rig, rotor, opt, perturbed(start, k, draw))
        out.append({"wall_per_simulated_s": wall / r["simulated_s"], "steps": r["steps"], "outcome": r["outcome"]})
    return out


def contact_span(fraction: float, last_s: float | None) -> str:
    if last_s is None:
        return "no contact"
    return f"in contact {fraction:.1%} of steps, last at {last_s:.4f} s"


def spread(x: list[float]) -> dict[str, float]:
    return {"median": statistics.median(x), "min": min(x), "max": max(x)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=0.5, help="simulated seconds per run, both tools (default 0.5)")
    ap.add_argument("--ross-tdb", choices=("A", "B"), default="B", help="the TDB that ROSS's single rub element sits at")
    ap.add_argument(
        "--free-step",
        type=float,
        default=8e-5,
        help="relev's free step in the adaptive scheme for the whole-fig7 lever row, s (default 8e-5)",
    )
    ap.add_argument(
        "--rub-step",
        type=float,
        default=1e-5,
        help="relev's rub step in the adaptive scheme for the whole-fig7 lever row and the second member set, s (default 1e-5)",
    )
    ap.add_argument(
        "--members",
        type=int,
        default=8,
        help="fig7 runs at the CLI defaults from initial states perturbed at 1e-12, timed by outcome (default 8)",
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if not 0.0 < args.duration <= MAX_DURATION_S:
        ap.error(f"--duration must be in (0, {MAX_DURATION_S}] s")
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    ross = import_ross()
    rig = load_rig()
    rotor = build_rotor(rig)
    full = load_scenario("fig7", rig)
    if args.duration >= min([d.start_s for d in full.disturbances] + [f.start_s for f in full.follow] + [full.duration_s]):
        ap.error("--duration reaches fig7's first event; this benchmark times its unbalance-only opening")
    sc = replace(full, duration_s=args.duration)
    case = build_ross_case(rig, rotor, sc, args.ross_tdb)
    basis = case.modal_basis()

    t0 = time.perf_counter()
    run_ross(case, WARMUP_S)
    ross_jit = time.perf_counter() - t0
    ross_first, _ = run_ross(case, args.duration)
    relev_first, _, _ = run_relev(sc, rig, rotor)

    ross_w: list[float] = []
    relev_w: list[float] = []
    relev_loop: list[float] = []
    ross_out: dict[str, Any] = {}
    relev_out: dict[str, Any] = {}
    levers = {
        "whole fig7, CLI defaults": SimOptions.adaptive(progress=False),
        "whole fig7, fixed 1e-5 s": SimOptions(progress=False),
        f"whole fig7, adaptive, free step {args.free_step:g} s": SimOptions.adaptive(free_step_s=args.free_step, progress=False),
        f"whole fig7, adaptive, rub step {args.rub_step:g} s": SimOptions.adaptive(rub_step_s=args.rub_step, progress=False),
    }
    member_options = {
        "CLI defaults": SimOptions.adaptive(progress=False),
        f"rub step {args.rub_step:g} s": SimOptions.adaptive(rub_step_s=args.rub_step, progress=False),
    }
    lever_w: dict[str, list[float]] = {k: [] for k in levers}
    lever_out: dict[str, dict[str, Any]] = {}
    member_w: dict[str, list[list[float]]] = {k: [] for k in member_options}
    members: dict[str, list[dict[str, Any]]] = {}
    for _ in range(args.repeats):
        w, ross_out = run_ross(case, args.duration)
        ross_w.append(w / args.duration)
        w, loop, relev_out = run_relev(sc, rig, rotor)
        relev_w.append(w / relev_out["simulated_s"])
        relev_loop.append(loop / relev_out["simulated_s"])
        for label, opt in levers.items():
            w, _, lever_out[label] = run_relev(full, rig, rotor, opt)
            lever_w[label].append(w / lever_out[label]["simulated_s"])
        for label, opt in member_options.items():
            members[label] = run_members(full, rig, rotor, args.members, opt)
            member_w[label].append([m["wall_per_simulated_s"] for m in members[label]])

    def paired(relev: list[float]) -> float:
        """ROSS's figure over relev's, repeat by repeat, the median over the repeats."""
        return statistics.median(r / x for r, x in zip(ross_w, relev))

    def by_outcome(label: str) -> dict[str, Any]:
        """Each outcome of the member set ``label``: its runs, their wall time per simulated
        second, and the paired ratio to ROSS of their median in each repeat."""
        runs = members.get(label, [])
        rows = {}
        for o in sorted({m["outcome"] for m in runs}):
            ks = [k for k, m in enumerate(runs) if m["outcome"] == o]
            rows[o] = {
                "runs": len(ks),
                "wall_per_simulated_s": spread([ws[k] for ws in member_w[label] for k in ks]),
                "ratio_ross_to_relev": paired([statistics.median(ws[k] for k in ks) for ws in member_w[label]]),
            }
        return rows

    summary = {
        "benchmark": "ross_rubbing",
        "simulated_s": args.duration,
        "step_s": STEP_S,
        "repeats": args.repeats,
        "ross": {
            "version": ross.__version__,
            "wall_per_simulated_s": spread(ross_w),
            "first_run_s": ross_first,
            "jit_warmup_run_s": ross_jit,
            "jit_warmup_simulated_s": WARMUP_S,
            "model": {
                "shaft_elements": len(case.rotor.shaft_elements),
                "nodes": len(case.rotor.nodes),
                "dof": int(case.rotor.ndof),
                "disk_elements": len(case.rotor.disk_elements),
                "bearing_elements": len(case.rotor.bearing_elements),
                "mass_kg": float(case.rotor.m),
                "reduction": f"pseudomodal, {N_MODES} modes",
                "modal_basis": basis,
                "lateral_modes": sum(b["motion"].startswith("lateral") for b in basis),
                "rub_element": case.rub_element,
                "rub_node": case.rub_node,
                "rub_tdb": case.tdb,
                "clearance_m": case.clearance_m,
                "contact_stiffness_n_m": case.contact_stiffness_n_m,
                "contact_damping_n_s_m": case.contact_damping_n_s_m,
                "friction_coeff": case.friction,
                "speed_rad_s": case.speed_rad_s,
                "unbalance_kg_m": case.unbalance_kg_m,
            },
            "contact": ross_out,
        },
        "relev": {
            "scenario": sc.name,
            "options": "SimOptions(progress=False): a fixed 1e-5 s step, ROSS's",
            "model": f"full FE, {rotor.n_dof} rotor coordinates + {2 * len(rig.tdb.stations)} TDB",
            "wall_per_simulated_s": spread(relev_w),
            "loop_wall_per_simulated_s": spread(relev_loop),
            "first_run_including_jit_s": relev_first,
            "contact": relev_out,
        },
        "relev_whole_fig7": {
            label: {
                "wall_per_simulated_s": spread(w),
                "ratio_ross_to_relev": paired(w),
                "contact_fraction": lever_out[label]["contact_fraction"],
                "steps": lever_out[label]["steps"],
            }
            for label, w in lever_w.items()
        },
        "ratio_ross_to_relev": paired(relev_w),
        "ratio_ross_to_relev_loop": paired(relev_loop),
        "relev_fig7_members": {
            label: {"runs": members.get(label, []), "by_outcome": by_outcome(label)} for label in member_options
        },
    }
    if args.json:
        print(json.dumps(summary, indent=2))
        return
    m = summary["ross"]["model"]
    print(f"fig7 opening, {args.duration:g} s simulated at {STEP_S:g} s, medians of {args.repeats} alternated runs")
    print(
        f"ROSS {ross.__version__} run_rubbing: {m['shaft_elements']} shaft elements, {m['dof']} DOF, "
        f"{m['disk_elements']} disks, {m['bearing_elements']} linear bearings, {m['mass_kg']:.3f} kg, "
        f"{N_MODES} pseudo-modes ({m['lateral_modes']} lateral)"
    )
    print("  modes (rad/s): " + ", ".join(f"{b['frequency_rad_s']:.0f} {b['motion']}" for b in basis))
    print(
        f"  rub at TDB-{case.tdb} (element {case.rub_element}, node {case.rub_node}): clearance "
        f"{case.clearance_m * 1e3:g} mm, k {case.contact_stiffness_n_m:.3g} N/m, c {case.contact_damping_n_s_m:g} N s/m, "
        f"mu {case.friction:g}"
    )
    print(f"  JIT warm-up ({WARMUP_S:g} s simulated) {ross_jit:.1f} s; first full run {ross_first:.1f} s")
    print(f"relev {summary['relev']['model']}; first run incl. JIT {relev_first:.1f} s; status {relev_out['status']}")
    print()
    print("                    median s/s  [min, max]")
    for label, w in (("ROSS run_rubbing", ross_w), ("relev run_scenario", relev_w), ("relev loop only", relev_loop)):
        print(f"{label:<20}{statistics.median(w):9.3f}   [{min(w):.3f}, {max(w):.3f}]")
    print(f"ratio ROSS/relev    {summary['ratio_ross_to_relev']:9.2f}   (loop only: {summary['ratio_ross_to_relev_loop']:.2f})")
    for label, row in summary["relev_whole_fig7"].items():
        w = row["wall_per_simulated_s"]
        frac = ", ".join(f"TDB-{n} {f:.0%}" for n, f in row["contact_fraction"].items())
        print(
            f"relev {label}: {w['median']:.3f} s/s [{w['min']:.3f}, {w['max']:.3f}], ratio ROSS/relev "
            f"{row['ratio_ross_to_relev']:.2f} ({row['steps']} steps; in contact {frac})"
        )
    for label, block in summary["relev_fig7_members"].items():
        if not block["runs"]:
            continue
        print(f"relev whole fig7, {label}, {len(block['runs'])} runs perturbed at 1e-12 (member 0 nominal), by outcome:")
        for o, row in block["by_outcome"].items():
            w = row["wall_per_simulated_s"]
            print(
                f"  {o}: {row['runs']} runs, {w['median']:.3f} s/s [{w['min']:.3f}, {w['max']:.3f}], "
                f"ratio ROSS/relev {row['ratio_ross_to_relev']:.2f}"
            )
    print()
    tail = f"tail = last {TAIL_FRACTION:.0%}"
    print(f"sanity check, not an accuracy claim (last run; {tail}; clearance {case.clearance_m * 1e3:g} mm):")
    print("            contact force (N)    rotor radius (mm)")
    print("              peak  tail mean     peak  tail max    contact")
    for name in case.tdb_nodes:
        if name == case.tdb:
            rf = f"{ross_out['peak_contact_force_N']:7.1f}  {ross_out['tail_mean_contact_force_N']:9.1f}"
            rc = contact_span(ross_out["contact_fraction"], ross_out["last_contact_s"])
        else:
            rf, rc = f"{'-':>7}  {'-':>9}", "no rub element in ROSS"
        rr = f"{ross_out['peak_rotor_radius_m'][name] * 1e3:7.3f}  {ross_out['tail_max_rotor_radius_m'][name] * 1e3:7.3f}"
        print(f"TDB-{name} ROSS  {rf}  {rr}    {rc}")
        lf = f"{relev_out['peak_contact_force_N'][name]:7.1f}  {relev_out['tail_mean_contact_force_N'][name]:9.1f}"
        lr = f"{relev_out['peak_rotor_radius_m'][name] * 1e3:7.3f}  {relev_out['tail_max_rotor_radius_m'][name] * 1e3:7.3f}"
        lc = contact_span(relev_out["contact_fraction"][name], relev_out["last_contact_s"][name])
        print(f"      relev {lf}  {lr}    {lc}")
    print("ROSS's force is k (r - c) on its displacement output (damping and friction parts left out)")


if __name__ == "__main__":
    main()
