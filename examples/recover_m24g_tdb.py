"""Optimal recovery of the 24 g case (the paper's 10 g) with the TDB inputs alone.

The rotor of recover_m24g.py, where the paper's TDB-only staggered strategy
ends in full rub: does a TDB-only trajectory over eight revolutions free it?
The case has no terminal hold: the replay shows what happens after the
inputs. The script runs what ``relev recover --case m24g_tdb`` runs
(recover_case.py), a long solve. ``--quick`` (well under a minute) is
a smoke run of every step: a 2-revolution grid with IPOPT capped at 10
iterations a stage, far too few for this case, so it shows the unconverged
path: reported, nothing exported, the paper's strategies and the figure
still made::

    python examples/recover_m24g_tdb.py [--quick] [--out DIR]
"""

from recover_case import SMOKE_QUICK, main

if __name__ == "__main__":
    main("m24g_tdb", SMOKE_QUICK)
