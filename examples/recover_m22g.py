"""Optimal recovery of the 22 g case (the paper's 7.5 g) with AMB and TDB inputs.

22 g per disk at 1170 rad/s: the paper's 600 N blow on Disk 2 leaves the
rotor in one-sided full rub on TDB-B. The script runs what ``relev recover
--case m22g`` runs, step by step (recover_case.py): the full case takes about
3.5 minutes on 2 cores. ``--quick`` (under a minute) solves a 3-revolution
horizon on 12 intervals per revolution, contact allowed in the first two,
with IPOPT alone and the homotopy from 0.1. That contact
grid is coarse (the case file resolves it at 96 intervals per revolution:
at 12 the OCP's model over-predicts the rub's force 2.8 times), so the quick
replay departs further from its prediction than the full case's::

    python examples/recover_m22g.py [--quick] [--out DIR]
"""

from recover_case import main

# Measured on this grid: from sigma = 1 (the cases' start) the first stage took
# 244 IPOPT iterations and the whole homotopy 362 (112 s); from sigma = 0.1,
# 129, 48 and a closing solve of 18 (195 iterations, 29 s, with another solve
# on the other core), to the same plan (1152 N predicted, 1621 N replayed).
# Started at 0.01 its one stage ends at another optimum, whose replay does not
# recover. A 2-revolution horizon, 8 intervals per revolution or a
# 1-revolution window each need more than 600 iterations in the first stage.
QUICK = {
    "horizon_revolutions": 3,
    "contact_revolutions": 2,
    "contact_intervals_per_revolution": 12,
    "solver": "ipopt",
    "sigma_start": 0.1,
    "sigma_end": 1e-6,
    "max_iter_per_stage": 1000,
}

if __name__ == "__main__":
    main("m22g", QUICK)
