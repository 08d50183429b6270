"""The source paper's reported numbers, read from ``analysis/paper.toml``.

Examples
--------
>>> paper()["section_5"]["figure_2"]["first_flexural_critical_rad_s"]
840.0
"""

from __future__ import annotations

import tomllib
from functools import cache
from pathlib import Path
from typing import Any

PAPER_FILE = Path(__file__).parent / "paper.toml"


@cache
def paper() -> dict[str, Any]:
    """The paper's numbers by section (a fresh copy is not needed: do not modify it)."""
    with PAPER_FILE.open("rb") as f:
        return tomllib.load(f)
