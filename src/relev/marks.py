"""Points marked on the maps and atlases: the paper's constant-speed
scenarios and the OCP cases, as (speed rad/s, unbalance kg per disk, label)."""

from __future__ import annotations

from relev.analysis.scenario import load_scenario
from relev.model.rig import Rig, load_rig

Mark = tuple[float, float, str]


def scenario_marks(rig_path: str | None) -> list[Mark]:
    """(speed, unbalance, name) of the constant-speed paper scenarios, for maps."""
    return _scenario_marks(load_rig(rig_path))


def _scenario_marks(rig: Rig) -> list[Mark]:
    marks = []
    for name in ("fig4", "fig5", "fig6", "fig7"):
        sc = load_scenario(name, rig)
        if not sc.speed.times_s[1:]:
            marks.append((sc.speed.speeds_rad_s[0], sc.unbalance_spec.mass_per_disk_kg, name))
    return marks


def scenario_and_case_marks(rig_path: str | None) -> list[Mark]:
    """The scenario marks and every shipped OCP case (``case <name>``), for atlases."""
    from relev.ocp.case import CASE_DIR, load_case

    rig = load_rig(rig_path)
    marks = _scenario_marks(rig)
    for p in sorted(CASE_DIR.glob("*.toml")):
        c = load_case(p, rig)
        marks.append((c.speed_rad_s, c.unbalance.mass_per_disk_kg, f"case {c.name}"))
    return marks
