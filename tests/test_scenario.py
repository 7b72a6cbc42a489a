"""Scenario format: loading, resolving, dumping, and bad input refused before any trial runs."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from softsim.cli.main import cli
from softsim.errors import SoftsimError
from softsim.task.scenario import dump_scenario, load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
# Every shipped scenario (the sweep_*.yaml files are sweeps over them, tested in test_sweep.py).
SHIPPED = sorted(p for p in SCENARIOS.glob("*.yaml") if not p.name.startswith("sweep_"))
LOCATED = re.compile(r"^error: .+\.yaml:\d+:\d+: [\w.\[\]]+: .+")


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenarios_load_resolved(path):
    scenario = load_scenario(path)
    assert Path(scenario.robot.description).is_absolute()
    assert len(set(scenario.object_labels)) == len(scenario.objects)


def test_dump_reloads_to_the_same_scenario(tmp_path):
    scenario = load_scenario(SCENARIOS / "quick.yaml")
    copy = tmp_path / "scenario.yaml"
    copy.write_text(dump_scenario(scenario))
    assert load_scenario(copy) == scenario


def _write_variant(tmp_path: Path, old: str, new: str) -> Path:
    text = (SCENARIOS / "quick.yaml").read_text()
    assert old in text, old
    text = text.replace("../descriptions/", str(SCENARIOS.parent / "descriptions") + "/").replace(old, new)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


BAD = {
    "unknown object": ("{object: dwarf}", "{object: gnome}", "objects[0].object", "unknown object"),
    "box outside reach": ("robot:", "world:\n  box: {position_m: [1.5, 0.0, 0.005]}\nrobot:",
                          "world.box.position_m", "outside the arm's reach"),
    "unreachable waypoint": ("robot:", "task: {transfer_height_m: 1.2}\nrobot:", "world.box.position_m",
                             "cannot reach waypoint 'transfer'"),
    "negative belt speed": ("robot:", "world:\n  conveyor: {belt_speed_m_s: -0.1}\nrobot:",
                            "world.conveyor.belt_speed_m_s", "belt speed must be > 0"),
    "stopped belt": ("robot:", "world:\n  conveyor: {belt_speed_m_s: 0}\nrobot:",
                     "world.conveyor.belt_speed_m_s", "belt speed must be > 0 m/s: the objects arrive"),
    "object file missing": ("{object: dwarf}", "{object: parts/widget.stl, mass_kg: 0.1}", "objects[0].object",
                            "object file 'parts/widget.stl' does not exist (looked for "),
    "description is a folder": ("pneunet3.yaml", "", "robot.description", "is a folder, not a file"),
    "zero trials": ("trials_per_object: 1", "trials_per_object: 0", "trials_per_object", "at least 1 trial"),
    "unknown field": ("seed: 7", "seed: 7\nsede: 8", "sede", "unknown field"),
    "short vector": ("grasp_offset_m: [-0.021, 0.0]", "grasp_offset_m: [-0.021]",
                     "objects[1].grasp_offset_m", "must have 2 items (got 1)"),
    "bad name": ("name: quick", 'name: "a/b"', "name", "must use only the characters A-Za-z0-9_.- (got 'a/b')"),
    "task pressure above the channels' maximum": (
        "robot:", "task: {pressure_pa: 1.0e9}\nrobot:", "task.pressure_pa",
        "1e+09 Pa (1.05e+09 Pa with its noise) is above the maximum of the description's channel 'ch0' "
        "(max_pressure_pa 60000 Pa)"),
    "task pressure whose noise passes the channels' maximum": (
        "robot:", "task: {pressure_pa: 58000}\nrobot:", "task.pressure_pa",
        "58000 Pa (60900 Pa with its noise) is above the maximum"),
    "object pressure above the channels' maximum": (
        "{object: dwarf}", "{object: dwarf, pressure_pa: 60001}", "objects[0].pressure_pa",
        "60001 Pa (63001.1 Pa with its noise) is above the maximum of the description's channel 'ch0'"),
    "long vector": ("grasp_offset_m: [-0.021, 0.0]", "grasp_offset_m: [-0.021, 0.0, 1.0]",
                    "objects[1].grasp_offset_m", "must have at most 2 items (got 3)"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_is_refused_before_any_trial(tmp_path, case):
    old, new, field, message = BAD[case]
    path = _write_variant(tmp_path, old, new)
    with pytest.raises(SoftsimError) as raised:
        load_scenario(path)
    assert raised.value.field_path == field
    assert message in raised.value.message
    assert raised.value.location.line is not None
    out = tmp_path / "out"
    result = CliRunner().invoke(cli, ["run", str(path), "--out", str(out), "--no-progress"])
    assert result.exit_code == 2, result.output
    line = result.output.strip().splitlines()[-1]
    assert LOCATED.match(line), line
    assert f": {field}: " in line
    assert not out.exists()  # nothing ran, nothing written


def test_cli_trials_zero_is_refused(tmp_path):
    result = CliRunner().invoke(cli, ["run", str(SCENARIOS / "quick.yaml"), "--trials", "0",
                                      "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "--trials: must be at least 1 trial" in result.output
    assert not (tmp_path / "out").exists()


def test_a_palm_radius_override_on_a_box_palm_is_refused():
    """It changed nothing (a box has no radius): refused, where it was silently ignored."""
    from softsim.world.scene import compile_robot

    scenario = load_scenario(SCENARIOS / "quick.yaml")
    robot = scenario.robot.model_copy(update={
        "description": str(SCENARIOS.parent / "descriptions" / "two_finger_dh.yaml"),
        "overrides": scenario.robot.overrides.model_copy(update={"palm_radius_m": 0.05})})
    with pytest.raises(SoftsimError, match="box palm") as raised:
        compile_robot(robot)
    assert raised.value.field_path == "robot.overrides.palm_radius_m"


def test_rk4_tolerance_takes_inf_as_the_docs_offer_and_refuses_nan(tmp_path):
    text = (SCENARIOS / "quick.yaml").read_text().replace(
        "  description: ../descriptions/pneunet3.yaml",
        f"  description: {SCENARIOS.parent / 'descriptions' / 'pneunet3.yaml'}\n  integrator: rk4\n"
        "  rk4_tolerance_rad: VALUE")
    (tmp_path / "inf.yaml").write_text(text.replace("VALUE", ".inf"))
    scenario = load_scenario(tmp_path / "inf.yaml")
    assert scenario.robot.rk4_tolerance_rad == float("inf")
    assert load_scenario_text(dump_scenario(scenario), tmp_path).robot.rk4_tolerance_rad == float("inf")
    (tmp_path / "nan.yaml").write_text(text.replace("VALUE", ".nan"))
    with pytest.raises(SoftsimError, match="robot.rk4_tolerance_rad: must be > 0"):
        load_scenario(tmp_path / "nan.yaml")


def load_scenario_text(text: str, folder: Path):
    """A scenario from YAML text, through a file as a user would give it."""
    path = folder / "written.yaml"
    path.write_text(text)
    return load_scenario(path)
