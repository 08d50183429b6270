"""relev: re-levitation of AMB rotors from persistent touchdown-bearing contact.

The command-line interface lives in :mod:`relev.cli`; the physics in
:mod:`model`, the linear analyses and the paper's scenarios in
:mod:`analysis`, and the optimal recovery problems in :mod:`ocp`.
"""

import os

# One BLAS thread per process: the matrices here are small, threaded BLAS
# only spins (a third of the OCP's wall time went to system time), the sweep
# workers already fill the cores, and single-threaded sums keep IPOPT's path
# and the sweep tables independent of thread timing.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
