"""The homotopy's closing solve: each node's contact fixed, no relaxation left.

Once a homotopy stage has converged at a small relaxation bound, the contact
at every node is plain to read: the rotor touches a TDB there (a force, no
gap) or it does not (a gap, no force). With that fixed, the complementarity
``0 <= lambda _|_ gap >= 0`` becomes two sets of ordinary constraints,

* touching: ``gap = 0`` and ``lambda >= 0``;
* not touching: ``lambda = 0`` and ``gap >= 0``,

and the relaxed products ``lambda * gap <= sigma`` are dropped. The NLP is
then smooth, and its solution is exactly complementary: where the homotopy
takes several stages to bring ``sigma`` from 1e-2 to 1e-8, this takes one
solve from the stage's own primal and dual point. If the contact read is
wrong the solve fails or is infeasible, and the homotopy goes on
(:func:`relev.ocp.solver.solve`). Only bounds change, so the solver is the
one the homotopy's warm stages use.

A solution of the fixed problem is a local optimum of the recovery problem
with that contact sequence; on ``m22g`` it has a 3 % lower objective than
the end of the full homotopy (0.4175 against 0.4320).
"""

from __future__ import annotations

import numpy as np

from relev.ocp.nlp import RecoveryNlp
from relev.ocp.solver_options import RESIDUAL_GOAL_M, RESIDUAL_GOAL_N


def contact_at_nodes(nlp: RecoveryNlp, z: np.ndarray) -> np.ndarray:
    """``(2, nodes)``: where the rotor touches each TDB at the scaled point ``z``:
    where its force in units of 1 N exceeds its gap in units of 10 nm (the
    goals of :func:`relev.ocp.solution.complementarity_residuals`)."""
    x, lam_n, _ = nlp.unscale(z)
    gap = nlp.gaps(x, lam_n)
    return np.maximum(lam_n, 0.0) / RESIDUAL_GOAL_N > np.maximum(gap, 0.0) / RESIDUAL_GOAL_M


def fixed_contact_bounds(nlp: RecoveryNlp, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(lbx, ubx, lbg, ubg)`` of the NLP with the contact at each node fixed as at ``z``.

    Touching nodes get ``gap = 0``, the others ``lambda = 0``; the
    complementarity rows are left unbounded.
    """
    touching = contact_at_nodes(nlp, z)
    lbx, ubx, lbg, ubg = nlp.lbx.copy(), nlp.ubx.copy(), nlp.lbg.copy(), nlp.ubg.copy()
    gap_rows = np.flatnonzero(nlp.row_group == "contact gap")
    for k in range(nlp.layout.n_nodes):
        rows = gap_rows[nlp.row_node[gap_rows] == k]
        forces = nlp.layout.control(k, "lam")
        if rows.size != forces.size:
            raise AssertionError(f"node {k}: {rows.size} gap rows for {forces.size} contact forces")
        for j in range(forces.size):
            if touching[j, k]:
                ubg[rows[j]] = 0.0
            else:
                lbx[forces[j]] = ubx[forces[j]] = 0.0
    lbg[nlp.comp_rows] = -np.inf
    ubg[nlp.comp_rows] = np.inf
    return lbx, ubx, lbg, ubg
