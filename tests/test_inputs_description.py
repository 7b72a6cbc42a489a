"""Descriptions that do not come as YAML: a ``.urdf.xacro`` or a tagged ``.urdf`` gets the checks a
YAML description gets, its problems located; a scenario may name either."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from softsim.cli.main import cli
from softsim.description.compiler import compile_file
from softsim.errors import SoftsimError
from softsim.task.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
DESCRIPTIONS = ROOT / "descriptions"
XACRO = (DESCRIPTIONS / "pneunet3.urdf.xacro").read_text().replace(
    "'calibration/pneunet_default.yaml'", repr(str(DESCRIPTIONS / "calibration" / "pneunet_default.yaml")))


@pytest.fixture(scope="module")
def compiled_urdf() -> str:
    """The tagged URDF of pneunet3.yaml."""
    return compile_file(DESCRIPTIONS / "pneunet3.yaml").urdf_text


@pytest.fixture
def runner(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return CliRunner()


def _position(text: str, offset: int) -> str:
    """``line:col`` of the element of ``text`` that holds ``offset``."""
    element = text.rindex("<", 0, offset + 1)
    line_start = text.rfind("\n", 0, element) + 1
    return f"{text.count(chr(10), 0, element) + 1}:{element - line_start + 1}"


def _refused(runner, tmp_path, command: str, source: Path) -> str:
    """The error ``softsim compile`` or ``check`` gives for ``source`` (after checking it exits 2
    without a traceback and writes nothing)."""
    before = sorted(tmp_path.iterdir())
    args = [command, str(source)] + (["-o", str(tmp_path / "out.urdf")] if command == "compile" else [])
    result = runner.invoke(cli, args)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and result.stdout == ""
    assert sorted(tmp_path.iterdir()) == before
    return result.stderr


@pytest.mark.parametrize("command", ["compile", "check"])
@pytest.mark.parametrize(
    "old, new, expected",
    [
        ('mass="0.12"', 'mass="-0.12"', "link[palm].inertial.mass.value: must be >= 0 (got '-0.12')"),
        ('flange="link6"', 'flange="link9"', "joint[palm_joint].parent: link 'link9' does not exist"),
        ('max_pressure_pa="60000"', 'max_pressure_pa="0"', "channel[ch0].max_pressure_pa: must be > 0"),
        ('model="${bending_model}"', 'model="spline"', "channel[ch0]: unknown bending model 'spline'"),
    ],
)
def test_xacro_gets_the_structural_checks(runner, tmp_path, command, old, new, expected):
    source = tmp_path / "robot.urdf.xacro"
    source.write_text(XACRO.replace(old, new, 1))
    assert _refused(runner, tmp_path, command, source).startswith(f"error: {source}: {expected}")


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ('<mass value="0.12"', '<mass value="-0.12"', "link[palm].inertial.mass.value: must be >= 0 (got '-0.12')"),
        ('<mass value="0.12"', '<mass value="nan"', "link[palm].inertial.mass.value: must be a finite number (got 'nan')"),
        ('<parent link="link6"', '<parent link="link9"', "joint[palm_joint].parent: link 'link9' does not exist"),
        ('<joint name="palm_joint"', '<joint name="joint1"', "joint[joint1]: two <joint>s are named 'joint1'"),
        ('<child link="palm"', '<child link="link6"',
         "joint[palm_joint].child: link 'link6' is already the child of joint 'joint6'"),
        ('izz="1e-12"', 'izz="-1e-12"', "inertial.inertia.izz: must be >= 0 (got '-1e-12')"),
        ('effort="50.0"', 'effort="lots"', "joint[joint1].limit.effort: must be a number (got 'lots')"),
        ('stiffness="', 'stiffness="-', "soft_joint.stiffness: must be > 0"),
        ('channel="ch0"', 'channel="ch7"', "soft_joint.channel: channel 'ch7' does not exist"),
    ],
)
def test_urdf_problems_are_located(runner, tmp_path, compiled_urdf, old, new, expected):
    text = compiled_urdf.replace(old, new, 1)
    source = tmp_path / "robot.urdf"
    source.write_text(text)
    error = _refused(runner, tmp_path, "check", source)
    assert error.startswith(f"error: {source}:{_position(text, compiled_urdf.index(old))}: ") and expected in error


def test_urdf_links_must_form_one_tree(runner, tmp_path, compiled_urdf):
    source = tmp_path / "robot.urdf"
    source.write_text(compiled_urdf.replace('<link name="palm">', '<link name="stray" />\n  <link name="palm">'))
    assert _refused(runner, tmp_path, "check", source).startswith(
        f"error: {source}:2:1: document: has 2 root links ['world', 'stray']")


def test_urdf_that_is_not_xml_or_not_utf8(runner, tmp_path):
    source = tmp_path / "bad.urdf"
    source.write_text('<robot name="r">\n  <link name="a">\n</robot>\n')
    assert _refused(runner, tmp_path, "check", source) == f"error: {source}:3:3: document: not valid XML: mismatched tag\n"
    source.write_bytes(b'<robot name="r\xe9">\n</robot>\n')
    assert _refused(runner, tmp_path, "check", source).startswith(f"error: {source}:1:15: document: not UTF-8 text")


def test_urdf_arm_of_a_yaml_description_is_checked_at_its_own_line(runner, tmp_path):
    import pybullet_data

    arm = (Path(pybullet_data.getDataPath()) / "xarm" / "xarm6_robot.urdf").read_text()
    arm = arm.replace('<mass value="1.71"', '<mass value="-1"', 1)
    (tmp_path / "arm.urdf").write_text(arm)
    text = (DESCRIPTIONS / "pneunet3.yaml").read_text()
    text = re.sub(r"path: pybullet_data:xarm/xarm6_robot.urdf", "path: arm.urdf", text)
    assert "path: arm.urdf" in text
    (tmp_path / "robot.yaml").write_text(text.replace("calibration/", f"{DESCRIPTIONS}/calibration/"))
    position = _position(arm, arm.index('<mass value="-1"'))
    assert _refused(runner, tmp_path, "check", tmp_path / "robot.yaml").startswith(
        f"error: {tmp_path / 'arm.urdf'}:{position}: link[link2].inertial.mass.value: must be >= 0 (got '-1')")


def _scenario(tmp_path: Path, robot_lines: str) -> Path:
    """scenarios/quick.yaml with one object and the given ``robot:`` block, in ``tmp_path``."""
    text = (ROOT / "scenarios" / "quick.yaml").read_text()
    text = re.sub(r"robot:\n  description: .*\n", "robot:\n" + robot_lines, text)
    text = re.sub(r"objects:\n(  - .*\n)+", "objects:\n  - {object: dwarf}\n", text)
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    return path


def test_scenario_may_name_a_xacro_description(tmp_path):
    path = _scenario(tmp_path, f"  description: {DESCRIPTIONS / 'pneunet3.urdf.xacro'}\n")
    scenario = load_scenario(path)  # compiles it, loads the robot and plans the dwarf's grasp
    assert scenario.robot.description.endswith("pneunet3.urdf.xacro")
    from softsim.world.scene import compile_robot

    assert compile_robot(scenario.robot).soft_joint_count == 30


def test_scenario_overrides_need_a_yaml_description(tmp_path):
    path = _scenario(tmp_path, f"  description: {DESCRIPTIONS / 'pneunet3.urdf.xacro'}\n"
                               "  overrides: {segments: 3}\n")
    with pytest.raises(SoftsimError) as caught:
        load_scenario(path)
    assert caught.value.field_path == "robot.overrides.segments"
    assert "YAML description only" in caught.value.message
    assert caught.value.location.file == path and caught.value.location.line is not None


@pytest.mark.parametrize("key", ["seed", "trials_per_object"])
def test_scenario_refuses_a_boolean_count(tmp_path, key):
    path = _scenario(tmp_path, f"  description: {DESCRIPTIONS / 'pneunet3.yaml'}\n")
    text = re.sub(rf"^{key}: .*$", f"{key}: true", path.read_text(), flags=re.MULTILINE)
    path.write_text(text)
    with pytest.raises(SoftsimError) as caught:
        load_scenario(path)
    line = text.count("\n", 0, text.index(f"{key}: true")) + 1
    assert str(caught.value) == f"{path}:{line}:{len(key) + 3}: {key}: must be a whole number (got a boolean true)"


def test_a_urdf_link_of_mass_zero_is_pybullets_static_link_and_is_taken(tmp_path):
    import pybullet_data

    kuka = Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"  # its base link has mass 0
    from softsim.description.urdf_source import check_structure, parse_urdf
    from softsim.errors import Location

    assert '<mass value="0.0"/>' in kuka.read_text()
    check_structure(parse_urdf(kuka.read_text(), Location(kuka), text_is_the_file=True))  # 0 is not negative


def test_a_scenario_whose_description_has_no_air_channel_is_refused(tmp_path):
    import pybullet_data

    arm = Path(pybullet_data.getDataPath()) / "xarm" / "xarm6_robot.urdf"
    path = _scenario(tmp_path, f"  description: {arm}\n")
    with pytest.raises(SoftsimError) as caught:
        load_scenario(path)
    assert caught.value.field_path == "robot.description" and "no air channel" in caught.value.message
