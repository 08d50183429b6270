"""Sweeps over speed, unbalance, disturbance and strategy on Dask, and the atlas drawn from them.

``spec`` (what to run), ``point`` (one point in the simulator), ``table``
(the stored results), ``engine`` (Dask, resume) and ``atlas`` (the figure).
"""
