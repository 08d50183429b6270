"""The rig file: default content and one clear error per kind of bad input."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from relev.model.config import ConfigError
from relev.model.rig import DEFAULT_RIG, load_rig

BATH = DEFAULT_RIG.read_text()


def test_default_rig_matches_table_1(rig):
    assert rig.shaft_length_m == pytest.approx(0.8)
    assert rig.sections[0].outer_diameter_m == pytest.approx(0.030)
    assert [d.mass_kg for d in rig.disks] == pytest.approx([1.08] * 3)
    assert rig.amb.clearance_m == pytest.approx(0.8e-3)
    assert rig.tdb.clearance_m == pytest.approx(0.4e-3)
    assert rig.amb.force_coefficient_n_m2_a2 == pytest.approx(5.8e-6)
    assert rig.tdb.support_stiffness_n_m == pytest.approx(6e7)
    assert rig.tdb.friction_coefficient == pytest.approx(0.15)
    assert rig.assembly_mass_kg() == pytest.approx(10.0, abs=0.1)


def test_layout_is_physically_plausible(rig):
    amb = sorted(s.position_m for s in rig.amb.stations)
    tdb = sorted(s.position_m for s in rig.tdb.stations)
    disks = [d.position_m for d in rig.disks]
    assert tdb[0] < amb[0] and amb[1] < tdb[1], "AMBs inboard of the TDBs"
    assert all(amb[0] < z < amb[1] for z in disks), "disks between the AMBs"


def test_every_assumed_value_is_marked(rig):
    needed = [
        "material.youngs_modulus_pa",
        "material.density_kg_m3",
        "material.poisson_ratio",
        "disk[0].position_m",
        "amb.station[0].position_m",
        "tdb.station[0].position_m",
        "lamination[0].position_m",
        "tdb.moving_mass_kg",
        "amb.bias_current_a",
    ]
    for k in needed:
        assert k in rig.assumptions, k


def edit(tmp_path: Path, old: str, new: str) -> Path:
    assert old in BATH, old
    p = tmp_path / "rig.toml"
    p.write_text(BATH.replace(old, new, 1))
    return p


BAD = [
    ("unknown key", "[drive]\n", "[drive]\nspeeed_rad_s = 3.0\n", r"drive\.speeed_rad_s: unknown key"),
    ("missing key", "clearance_m = 0.4e-3\n", "", r"tdb\.clearance_m: missing key"),
    ("non-positive dimension", "width_m = 0.030", "width_m = -0.030", r"tdb\.width_m: must be positive"),
    (
        "zero dimension",
        "outer_diameter_m = 0.030",
        "outer_diameter_m = 0.0",
        r"shaft\.section\[0\]\.outer_diameter_m: must be positive",
    ),
    (
        "station outside the shaft",
        'name = "B"\nposition_m = 0.765',
        'name = "B"\nposition_m = 0.85',
        r"tdb\.station\[1\]\.position_m: .*outside the shaft",
    ),
    (
        "TDB clearance >= AMB clearance",
        "clearance_m = 0.4e-3",
        "clearance_m = 0.9e-3",
        r"tdb\.clearance_m: .*must be smaller than the AMB clearance",
    ),
    (
        "total mass",
        'mass_kg = 1.08\nouter_radius_m = 0.040\ninner_radius_m = 0.015\n\n[[disk]]\nname = "disk2"',
        'mass_kg = 1.5\nouter_radius_m = 0.040\ninner_radius_m = 0.015\n\n[[disk]]\nname = "disk2"',
        r"shaft\.assembly_mass_kg: .*not the stated 10",
    ),
    (
        "not a number",
        "friction_coefficient = 0.15",
        'friction_coefficient = "high"',
        r"tdb\.friction_coefficient: expected a number",
    ),
    ("bias current inconsistent", "bias_current_a = 3.714", "bias_current_a = 5.0", r"amb\.bias_current_a: .*capacity"),
    (
        "assumption names no key",
        '"tdb.moving_mass_kg" =',
        '"tdb.moving_mass_lb" =',
        r"assumptions\.tdb\.moving_mass_lb: names no key",
    ),
]


@pytest.mark.parametrize("label,old,new,pattern", BAD, ids=[b[0] for b in BAD])
def test_bad_rig_gives_one_message_naming_file_and_key(tmp_path, label, old, new, pattern):
    p = edit(tmp_path, old, new)
    with pytest.raises(ConfigError) as e:
        load_rig(p)
    msg = str(e.value)
    assert msg.startswith(str(p)), msg
    assert re.search(pattern, msg), msg


def test_syntax_error_and_missing_file(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[rig\nname=")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_rig(p)
    with pytest.raises(ConfigError, match="file not found"):
        load_rig(tmp_path / "nope.toml")


def test_cli_bad_rig_exits_2_without_traceback(tmp_path):
    p = edit(tmp_path, "width_m = 0.030", "width_m = 0.0")
    r = subprocess.run([sys.executable, "-m", "relev.cli", "rig", "--rig", str(p)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert str(p) in r.stderr and "tdb.width_m" in r.stderr
    assert r.stdout == ""


def test_cli_rig_json_lists_everything(tmp_path):
    import json

    r = subprocess.run([sys.executable, "-m", "relev.cli", "rig", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert {"shaft_sections", "material", "lumped_bodies", "amb", "tdb", "mesh"} <= set(d)
    assert {"youngs_modulus_pa", "shear_modulus_pa", "poisson_ratio", "density_kg_m3"} <= set(d["material"])
    assert all({"position_m", "mass_kg", "polar_inertia_kg_m2", "diametral_inertia_kg_m2"} <= set(b) for b in d["lumped_bodies"])
    assert len(d["mesh"]["node_positions_m"]) == d["mesh"]["n_nodes"]
