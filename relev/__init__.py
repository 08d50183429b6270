"""relev: re-levitation of AMB rotors from persistent touchdown-bearing contact.

The command-line interface lives in :mod:`relev.cli`; the physics in
:mod:`model`, the linear analyses and the paper's scenarios in
:mod:`analysis`, and the optimal recovery problems in :mod:`ocp`.
"""
