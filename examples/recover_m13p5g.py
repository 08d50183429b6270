"""Optimal recovery of the paper's Figure 3 unbalance, 13.5 g per disk at 950 rad/s.

At the top of its contact band in this model the paper's 600 N blow leaves
an intermittent (bouncing) rub on both TDBs; the paper gives no recovery for
it. At 950 rad/s the free orbit passes 15 um inside the clearance at TDB-B,
so the case plans 12 revolutions and holds the final two on the free orbit:
a long cold solve (the case file suggests a warm start from a 6-revolution
plan, which recover_m24g_tdb_long.py shows how to pass). The script runs what ``relev recover --case m13p5g``
runs (recover_case.py). ``--quick`` (well under a minute) is a smoke run of
every step: a 2-revolution grid holding the last one, with IPOPT capped at
10 iterations a stage, far too few for this case, so it shows the
unconverged path: reported, nothing exported, the paper's strategies and the
figure still made::

    python examples/recover_m13p5g.py [--quick] [--out DIR]
"""

from recover_case import SMOKE_QUICK, main

# the case's two held revolutions would not leave the contact window out
QUICK = {**SMOKE_QUICK, "orbit_hold_revolutions": 1}

if __name__ == "__main__":
    main("m13p5g", QUICK)
