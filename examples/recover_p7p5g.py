"""The paper's own 7.5 g unbalance: in this model the rotor does not stay in rub.

At 7.5 g per disk and 1170 rad/s the paper's 600 N blow on Disk 2 throws the
rotor onto its TDBs, but it is contact-free again before the OCP would start
and stays so without inputs (results/coexistence). The script runs the first
steps of ``relev recover --case p7p5g`` (recover_case.py), finds nothing to
recover and stops, as the command does; ``m22g`` stands in for the paper's
7.5 g case. ``--quick`` changes nothing: the check takes seconds::

    python examples/recover_p7p5g.py [--quick] [--out DIR]
"""

from recover_case import main

if __name__ == "__main__":
    main("p7p5g", quick={})
