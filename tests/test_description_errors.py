"""Bad descriptions, through the CLI: ``file:line:col: field.path: message``, exit 2, nothing written."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from softsim.cli.main import cli

DESCRIPTIONS = Path(__file__).resolve().parents[1] / "descriptions"
ERROR_LINE = re.compile(r"^error: [^:]+:\d+:\d+: [\w.\[\]]+: .+", re.MULTILINE)
GOOD = """\
name: good
arm:
  kind: urdf
  path: pybullet_data:xarm/xarm6_robot.urdf
  flange_link: link6
gripper:
  fingers:
    count: 2
    template:
      length_m: 0.1
      segments: 4
actuation:
  channels:
    - name: ch0
      max_pressure_pa: 60000.0
      calibration: {model: poly2, parameters: [3.0e-05, 2.0e-10]}
"""

BAD = {
    "malformed_yaml": (GOOD.replace("count: 2", "count: [2"), "document", "malformed YAML"),
    "unknown_key": (GOOD.replace("segments: 4", "segments: 4\n      lenght_m: 0.1"),
                    "gripper.fingers.template.lenght_m", "unknown field 'lenght_m'"),
    "wrong_type": (GOOD.replace("segments: 4", "segments: many"),
                   "gripper.fingers.template.segments", "whole number"),
    "missing_field": (GOOD.replace("      max_pressure_pa: 60000.0\n", ""),
                      r"actuation.channels[0].max_pressure_pa", "field required"),
    "negative_length": (GOOD.replace("length_m: 0.1", "length_m: -0.1"),
                        "gripper.fingers.template.length_m", "must be > 0"),
    "zero_length": (GOOD.replace("length_m: 0.1", "length_m: 0"),
                    "gripper.fingers.template.length_m", "must be > 0"),
    "boolean_segments": (GOOD.replace("segments: 4", "segments: true"),
                         "gripper.fingers.template.segments", "must be a whole number (got a boolean true)"),
    "boolean_count": (GOOD.replace("count: 2", "count: true"),
                      "gripper.fingers.count", "must be a whole number (got a boolean true)"),
    "boolean_mass": (GOOD.replace("fingers:\n", "palm: {mass_kg: true}\n  fingers:\n"),
                     "gripper.palm.mass_kg", "must be a number (got a boolean true)"),
    "not_utf8": (GOOD.replace("name: good", "name: g\udcffood"), "document", "not UTF-8 text (byte 0xff"),
    "no_segments": (GOOD.replace("segments: 4", "segments: 0"),
                    "gripper.fingers.template.segments", "must be >= 1"),
    "unknown_dof": (GOOD.replace("segments: 4", "segments: 4\n      dofs: [bend, wiggle]"),
                    "gripper.fingers.template.dofs[1]", "must be one of"),
    "overlapping_roots": (GOOD.replace("count: 2", "count: 2\n    radius_m: 0.004"),
                          "gripper.fingers.radius_m", "finger 'f1''s root overlaps finger 'f0''s on the palm"),
    "no_bend_dof": (GOOD.replace("segments: 4", "segments: 4\n      dofs: [lateral]"),
                    "gripper.fingers.template.dofs", "has no bend DOF (dofs: lateral): air drives only the bend joints"),
    "stiffness_for_a_missing_dof": (GOOD.replace("segments: 4", "segments: 4\n      stiffness: {twist: 0.3}"),
                                    "gripper.fingers.template.stiffness.twist", "the finger has no twist DOF (dofs: bend)"),
    "damping_for_a_missing_dof": (GOOD.replace("    count: 2\n    template:\n", "    - damping: {coefficient: {stretch: 0.1}}\n"),
                                  "gripper.fingers[0].damping.coefficient.stretch", "the finger has no stretch DOF"),
    "unused_channel": (GOOD.replace("segments: 4", "segments: 4\n      channel: ch0") + "    - {name: spare, max_pressure_pa: 1.0e4, calibration: {model: poly1, parameters: [1.0e-5]}}\n",
                       "actuation.channels[1].name", "no finger uses channel 'spare'"),
    "missing_channel": (GOOD.replace("segments: 4", "segments: 4\n      channel: nope"),
                        "gripper.fingers.template.channel", "does not exist"),
    "missing_urdf": (GOOD.replace("xarm6_robot.urdf", "no_such_arm.urdf"), "arm.path", "does not exist"),
    "missing_calibration": (GOOD.replace("{model: poly2, parameters: [3.0e-05, 2.0e-10]}", "{file: nowhere.yaml}"),
                            "actuation.channels[0].calibration.file", "does not exist"),
    "unknown_model": (GOOD.replace("model: poly2", "model: spline"),
                      "actuation.channels[0].calibration.model", "unknown bending model"),
    "python_tag": (GOOD.replace("name: good", "name: !!python/object/apply:os.system ['touch PWNED']"),
                   "name", "tags are not allowed"),
    "custom_tag": (GOOD.replace("count: 2", "count: !int 2"), "gripper.fingers.count", "tags are not allowed"),
    "flange_not_in_urdf": (GOOD.replace("flange_link: link6", "flange_link: link9"), "arm.flange_link", "not in"),
    "finger_off_palm": (GOOD.replace("count: 2", "count: 2\n    radius_m: 0.5"), "gripper.fingers.radius_m",
                        "root, 0.5 m from the palm axis, lies outside the palm's"),
    "map_bends_backwards": (GOOD.replace("parameters: [3.0e-05, 2.0e-10]", "parameters: [-1.0e-4, 1.0e-9]"),
                            "actuation.channels[0].calibration", "bends the finger backwards: -2.5 rad at 5.01e+04 Pa"),
    # a poly2 peaking at 30 kPa: more air, less bend past it
    "map_bends_less_with_more_air": (GOOD.replace("parameters: [3.0e-05, 2.0e-10]", "parameters: [6.0e-05, -1.0e-9]"),
                                     "actuation.channels[0].calibration", "bends the finger less as pressure rises"),
}


@pytest.fixture
def runner(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return CliRunner()


def _assert_clean_error(result, field_path: str, fragment: str):
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    match = ERROR_LINE.search(result.output)
    assert match, result.output
    assert f": {field_path}: " in match.group(0)
    assert fragment in match.group(0)


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_description_compile(runner, tmp_path, case):
    text, field_path, fragment = BAD[case]
    source = tmp_path / "robot.yaml"
    source.write_bytes(text.encode("utf-8", "surrogateescape"))  # \udcff writes the byte 0xff
    result = runner.invoke(cli, ["compile", str(source), "-o", str(tmp_path / "out.urdf")])
    _assert_clean_error(result, field_path, fragment)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.yaml"]  # nothing left behind


@pytest.mark.parametrize("case", ["unknown_key", "python_tag", "missing_urdf"])
def test_bad_description_check(runner, tmp_path, case):
    text, field_path, fragment = BAD[case]
    source = tmp_path / "robot.yaml"
    source.write_text(text)
    _assert_clean_error(runner.invoke(cli, ["check", str(source)]), field_path, fragment)


def test_error_points_at_the_right_line(runner, tmp_path):
    source = tmp_path / "robot.yaml"
    source.write_text(BAD["negative_length"][0])
    result = runner.invoke(cli, ["check", str(source)])
    assert f"{source}:10:17: gripper.fingers.template.length_m: must be > 0" in result.output


@pytest.mark.parametrize(
    "body, line",
    [
        ('<link name="a"><visual><geometry><box size="${undefined_size} 1 1"/></geometry></visual></link>', 3),
        ('<link name="a">', 4),
    ],
)
def test_xacro_error(runner, tmp_path, body, line):
    source = tmp_path / "robot.urdf.xacro"
    source.write_text(
        '<?xml version="1.0"?>\n<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">\n'
        f"{body}\n</robot>\n"
    )
    result = runner.invoke(cli, ["compile", str(source), "-o", str(tmp_path / "out.urdf")])
    _assert_clean_error(result, "xacro", "")
    assert f"{source}:{line}:" in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.urdf.xacro"]


def test_compile_writes_and_summarises(runner, tmp_path):
    result = runner.invoke(cli, ["compile", str(DESCRIPTIONS / "pneunet3.yaml")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "pneunet3.urdf").is_file()
    assert "6 movable arm joints, 30 soft joints, 3 channels" in result.output
    assert [p.name for p in tmp_path.iterdir()] == ["pneunet3.urdf"]  # no temporary file left


def test_check_writes_nothing(runner, tmp_path):
    result = runner.invoke(cli, ["check", str(DESCRIPTIONS / "pneunet3.urdf.xacro")])
    assert result.exit_code == 0, result.output
    assert "30 soft joints" in result.output and list(tmp_path.iterdir()) == []


def test_schema_stdout_is_json(runner, tmp_path):
    result = runner.invoke(cli, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    assert schema["title"] == "Description" and "arm" in schema["properties"]
    assert runner.invoke(cli, ["schema", "-o", str(tmp_path / "s.json")]).exit_code == 0
    assert json.loads((tmp_path / "s.json").read_text()) == schema
