"""relev: re-levitation of AMB rotors from persistent touchdown-bearing contact.

The physics lives in :mod:`relev.model`, the linear analyses and the paper's
scenarios in :mod:`relev.analysis`, the optimal recovery problems in
:mod:`relev.ocp`, and the command-line interface in :mod:`relev.cli`.

Importing any of them runs this module first. It limits every BLAS library
in the process to one thread, whatever was imported before: the matrices
here are small, so threaded BLAS only spins (a third of the OCP's wall time
went to system time), the sweep workers already fill the cores, and
single-threaded sums keep a run's numbers independent of thread timing.

It also clears numba's cache of the model's compiled functions when any of
the model's sources has changed since it was filled
(:mod:`relev.jit_cache`), which numba alone does not notice.
"""

import os

# For libraries loaded from now on (and worker processes) ...
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as _np  # noqa: E402  (after the variables: its BLAS reads them when it loads)
from threadpoolctl import threadpool_limits as _threadpool_limits  # noqa: E402

# ... and for those a user's script loaded before importing relev.
_threadpool_limits(limits=1)

from relev import jit_cache as _jit_cache  # noqa: E402
from relev.model.provenance import package_dir as _package_dir  # noqa: E402

_jit_cache.clear_stale(_package_dir("relev.model"))

del _np, _var
