"""Optimal recovery of the 22 g case (the paper's 7.5 g) with the TDB inputs alone.

The rotor of recover_m22g.py, freed by the two TDB pistons only. They can
only push: they release the rotor by following it until the AMB loop has
drawn it inward, so the case resolves the contact over three revolutions,
keeps the approach to either ring slow and keeps the modes to 12,000 rad/s.
The script runs what ``relev recover --case m22g_tdb`` runs (recover_case.py),
about 25 minutes on 2 cores. ``--quick`` (well under a minute) is
a smoke run of every step: a 2-revolution grid with IPOPT capped at 10
iterations a stage, far too few for this case (on recover_m22g.py's quick
grid its first two stages alone take over three minutes), so it shows the
unconverged path: reported, nothing exported, the paper's strategies and the
figure still made::

    python examples/recover_m22g_tdb.py [--quick] [--out DIR]
"""

from recover_case import SMOKE_QUICK, main

if __name__ == "__main__":
    main("m22g_tdb", SMOKE_QUICK)
