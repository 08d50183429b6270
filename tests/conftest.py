"""Shared fixtures: the default rig and its models are built once per session."""

from __future__ import annotations

import pytest

import relev  # noqa: F401  (first: single-threaded BLAS, as under the CLI)

# isort: split

from model.rig import load_rig
from model.rotor import build_rotor
from model.simulation.assembly import build_sim_model


@pytest.fixture(scope="session")
def rig():
    return load_rig()


@pytest.fixture(scope="session")
def rotor(rig):
    return build_rotor(rig)


@pytest.fixture(scope="session")
def sim_model(rig, rotor):
    return build_sim_model(rig, rotor)
