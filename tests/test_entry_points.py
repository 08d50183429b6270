"""Entry points set the process up as the CLI does before loading numerical libraries."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NUMERICAL = {"numpy", "scipy", "casadi", "numba", "matplotlib", "control", "model", "analysis", "ocp"}


def _top_level_imports(path: Path) -> list[str]:
    names = []
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import):
            names += [a.name.split(".")[0] for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("path", sorted((ROOT / "benchmarks").glob("*.py")), ids=lambda p: p.name)
def test_benchmarks_import_relev_before_any_numerical_library(path):
    # relev sets one BLAS thread, read when numpy loads OpenBLAS: a benchmark
    # that loads numpy first runs threaded BLAS and, on the rub's sensitive
    # dynamics, solves another start than `relev recover`
    names = _top_level_imports(path)
    first_numerical = next((k for k, n in enumerate(names) if n in NUMERICAL), len(names))
    assert "relev" in names[:first_numerical], f"{path.name}: relev does not come first in {names[: first_numerical + 1]}"
