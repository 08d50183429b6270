"""The docstring examples of every module, run on the installed package."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import relev
import relev.analysis
import relev.model
import relev.ocp

PACKAGES = (relev, relev.model, relev.ocp, relev.analysis)


def _modules() -> list[str]:
    # each top folder on its own: in an editable install they are not below relev/
    names = {p.__name__ for p in PACKAGES}
    for p in PACKAGES[1:]:
        names |= {m.name for m in pkgutil.walk_packages(p.__path__, p.__name__ + ".")}
    names |= {m.name for m in pkgutil.iter_modules(relev.__path__, "relev.")}
    return sorted(n for n in names if not n.endswith("__main__"))


def _with_examples() -> list[str]:
    finder = doctest.DocTestFinder()
    out = []
    for name in _modules():
        mod = importlib.import_module(name)
        if any(t.examples for t in finder.find(mod, name)):
            out.append(name)
    return out


def test_every_package_folder_is_found():
    names = _modules()
    for part in ("relev.model.rig", "relev.model.simulation.runner", "relev.ocp.problem", "relev.analysis.sweep.spec"):
        assert part in names


@pytest.mark.parametrize("name", _with_examples())
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    failures, tried = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert tried > 0
    assert failures == 0, f"{failures} of {tried} examples in {name} failed (run python -m doctest -v on it)"
