"""Start-up and layering: ``relev --help`` loads no heavy library, and the
relev-internal imports (read from the sources with ``ast``, those inside
functions included) keep model < analysis < ocp < CLI with no circle."""

from __future__ import annotations

import ast
import json
import resource
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# source folder -> the package it installs as (pyproject.toml [tool.setuptools.package-dir])
SOURCES = {"src/relev": "relev", "model": "relev.model", "ocp": "relev.ocp", "analysis": "relev.analysis"}

HEAVY = ("casadi", "scipy", "matplotlib", "numba", "dask", "control", "relev.ocp", "relev.analysis")

# The only relev.analysis modules relev.ocp may use: the strategies the
# recovery and robustness studies compare with the optimal inputs (the
# paper's, and the release-and-hold strategy).
OCP_MAY_IMPORT_FROM_ANALYSIS = {"relev.analysis.strategies", "relev.analysis.release_and_hold"}

HELP_SCRIPT = """
import contextlib, io, json, sys
import relev.cli

def run(argv):
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            relev.cli.main(argv)
        except SystemExit:
            pass

run(["--help"])
for c in relev.cli.SUBCOMMANDS:
    run([c.name, "--help"])
heavy = {heavy!r}
print(json.dumps(sorted(m for m in sys.modules if any(m == h or m.startswith(h + ".") for h in heavy))))
"""


def test_help_imports_no_heavy_module():
    r = subprocess.run(
        [sys.executable, "-c", HELP_SCRIPT.format(heavy=HEAVY)], capture_output=True, text=True, check=True, cwd=ROOT
    )
    assert json.loads(r.stdout) == []


def test_help_takes_little_cpu():
    """The goal is 0.5 s of CPU (about 0.23 s on a quiet machine); the bound is
    four times that, so that a loaded machine cannot fail it, while an
    import of the numerical stack (2-3 s) still does."""

    def cpu() -> float:
        u = resource.getrusage(resource.RUSAGE_CHILDREN)
        return u.ru_utime + u.ru_stime

    times = []
    for _ in range(3):  # the best of three: a loaded machine slows a run, not all three
        t0 = cpu()
        subprocess.run([sys.executable, "-m", "relev.cli", "--help"], capture_output=True, check=True)
        times.append(cpu() - t0)
    assert min(times) <= 2.0, times


# --- the import graph ----------------------------------------------------------


def _modules() -> dict[str, Path]:
    mods = {}
    for folder, package in SOURCES.items():
        base = ROOT / folder
        for p in sorted(base.rglob("*.py")):
            rel = p.relative_to(base).with_suffix("").parts
            if rel[-1] == "__init__":
                rel = rel[:-1]
            mods[".".join((package, *rel))] = p
    return mods


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The relev modules ``name`` imports, anywhere in its source."""
    is_package = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = name.split(".")
                base = parts[: len(parts) - node.level + (1 if is_package else 0)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:
                # from a.b import c: the module a.b.c if there is one, else a.b
                found.add(f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod)
    return {m for m in found if m == "relev" or m.startswith("relev.")}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}
CLI_LAYER = {m for m in MODULES if MODULES[m].parent == ROOT / "src" / "relev" and m != "relev"}


def _under(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def _offending(package: str, forbidden) -> dict[str, list[str]]:
    bad = {m: sorted(i for i in GRAPH[m] if forbidden(i)) for m in GRAPH if _under(m, package)}
    return {m: v for m, v in bad.items() if v}


def test_the_graph_reads_every_source_folder():
    assert {"relev", "relev.cli", "relev.command", "relev.results", "relev.model.rig", "relev.ocp.case"} <= set(MODULES)
    assert any(_under(m, "relev.analysis.sweep") for m in MODULES)
    assert "relev.command" in GRAPH["relev.sim_commands"]
    assert "relev.analysis.strategies" in GRAPH["relev.ocp.replay"]


def test_model_imports_neither_ocp_nor_analysis_nor_the_cli():
    assert _offending("relev.model", lambda i: _under(i, "relev.ocp") or _under(i, "relev.analysis") or i in CLI_LAYER) == {}


def test_analysis_imports_neither_ocp_nor_the_cli():
    assert _offending("relev.analysis", lambda i: _under(i, "relev.ocp") or i in CLI_LAYER) == {}


def test_ocp_imports_analysis_only_for_the_paper_strategies_and_not_the_cli():
    def forbidden(i: str) -> bool:
        return (_under(i, "relev.analysis") and i not in OCP_MAY_IMPORT_FROM_ANALYSIS) or i in CLI_LAYER

    assert _offending("relev.ocp", forbidden) == {}


def test_only_the_cli_imports_the_cli():
    assert sorted(m for m in GRAPH if "relev.cli" in GRAPH[m] and m != "relev.cli") == []


def test_command_helpers_import_no_command_module():
    commands = {m for m in CLI_LAYER if m.endswith("_commands")} | {"relev.results", "relev.cli"}
    assert GRAPH["relev.command"] & commands == set()


def _cycle(nodes: set[str]) -> list[str] | None:
    """A cycle among ``nodes`` (the modules on it), or None."""
    state: dict[str, int] = {}  # 1 on the path, 2 done
    path: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        path.append(n)
        for m in sorted(GRAPH[n] & nodes):
            if state.get(m) == 1:
                return [*path[path.index(m) :], m]
            if m not in state and (c := visit(m)):
                return c
        path.pop()
        state[n] = 2
        return None

    for n in sorted(nodes):
        if n not in state and (c := visit(n)):
            return c
    return None


def test_the_cli_layer_has_no_import_cycle():
    assert _cycle(CLI_LAYER | {"relev"}) is None


def test_the_cycle_finder_finds_one(monkeypatch):
    monkeypatch.setitem(GRAPH, "relev.command", GRAPH["relev.command"] | {"relev.sim_commands"})
    assert _cycle(CLI_LAYER) == ["relev.command", "relev.sim_commands", "relev.command"]
