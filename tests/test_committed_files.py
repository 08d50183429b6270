"""Committed files are portable and speak of relev itself: no machine paths in
``results/``, and no pointers to files or history outside the repository."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TEXT_SUFFIXES = {".json", ".csv", ".md", ".toml", ".txt", ".py"}
# a path from the file-system root (POSIX or a Windows drive), as a machine writes it
ABSOLUTE = re.compile(r"""(?:^|[\s"'(=,\[])(?:/(?:work|home|root|tmp|usr|opt|var|Users|mnt)/|[A-Za-z]:\\)""")
# pointers a reader of the repository cannot follow
FOREIGN = re.compile(r"REFERENCE\.md|git show [0-9a-f]{6,}|site-packages")


def _text_files(*folders: str) -> list[Path]:
    files = [p for f in folders for p in (ROOT / f).rglob("*") if p.is_file() and p.suffix in TEXT_SUFFIXES]
    return [p for p in files if ".venv" not in p.parts and "__pycache__" not in p.parts]


def _hits(files: list[Path], pattern: re.Pattern[str]) -> list[str]:
    hits = []
    for p in files:
        for n, line in enumerate(p.read_text(errors="replace").splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{p.relative_to(ROOT) if p.is_relative_to(ROOT) else p}:{n}: {line.strip()[:120]}")
    return hits


def test_the_scanner_finds_what_it_looks_for(tmp_path):
    bad = tmp_path / "x.json"
    bad.write_text('{"spec": "/work/main/analysis/sweep_specs/atlas.toml"}\nsee REFERENCE.md\n')
    assert len(_hits([bad], ABSOLUTE)) == 1 and len(_hits([bad], FOREIGN)) == 1
    good = tmp_path / "y.json"
    good.write_text('{"spec": "analysis/sweep_specs/atlas.toml", "ratio": "1/2", "unit": "N/m"}\n')
    assert _hits([good], ABSOLUTE) == []


@pytest.mark.skipif(not (ROOT / "results").is_dir(), reason="no results/ beside the tests")
def test_committed_results_hold_no_absolute_path():
    assert _hits(_text_files("results"), ABSOLUTE) == []


def test_sources_and_docs_point_at_nothing_outside_the_repository():
    files = [*_text_files("model", "ocp", "analysis", "src", "docs", "benchmarks"), ROOT / "README.md"]
    files = [p for p in files if p.exists() and p != Path(__file__).resolve()]
    assert _hits(files, FOREIGN) == []
