"""Optimal recovery of the 24 g case (the paper's 10 g) with AMB and TDB inputs.

24 g per disk at 1170 rad/s: the paper's 600 N blow on Disk 2 leaves a
one-sided full rub on TDB-B of 1.2 kN mean, the heaviest of the full-rub band
without AMB contact. The case resolves three revolutions of contact, holds the
contact-free orbit over the last revolution and brings the AMB integrators'
wind-up back within 0.1 A, which makes the cold solve an hour-scale job
(docs/solver.md). The script runs what ``relev recover --case m24g`` runs
(recover_case.py). ``--quick`` (well under a minute) is a smoke run of every
step: a 2-revolution grid with IPOPT capped at 10 iterations a stage, far too
few for this case, so it shows the unconverged path: reported, nothing
exported, the paper's strategies and the figure still made::

    python examples/recover_m24g.py [--quick] [--out DIR]
"""

from recover_case import SMOKE_QUICK, main

if __name__ == "__main__":
    main("m24g", SMOKE_QUICK)
