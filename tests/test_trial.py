"""Trials: a success is a real success, and every failure outcome can be provoked."""

from __future__ import annotations

import shutil
from pathlib import Path

import pybullet as p
import pytest

from softsim.task.scenario import load_scenario
from softsim.task.trial import PHASES, TrialSpec, run_trial
from softsim.world.objects import object_pose

ROOT = Path(__file__).resolve().parent.parent
QUICK = ROOT / "scenarios" / "quick.yaml"
TASK_SOURCES = [ROOT / "softsim" / "task" / name for name in ("trial.py", "planner.py", "batch.py")] + [
    ROOT / "softsim" / "world" / "scene.py", ROOT / "softsim" / "control" / "arm.py",
    ROOT / "softsim" / "control" / "pneumatic.py"]


@pytest.fixture(scope="module")
def quick():
    return load_scenario(QUICK)


def _spec(scenario, index: int, seed: int = 5) -> TrialSpec:
    return TrialSpec(0, index, scenario.object_labels[index], seed)


def _with_task(scenario, **task):
    return scenario.model_copy(update={"task": scenario.task.model_copy(update=task)})


class Witness:
    """An observer that records what a real grasp must show, from pybullet directly."""

    sample_period_s = 0.0

    def __init__(self):
        self.events, self.samples, self.ends = [], [], []

    def on_start(self, info, scene):
        self.scene = scene
        self.object_id = next(iter(scene.object_ids.values()))
        self.fingers = {i for i, n in scene.link_names.items() if n.startswith("f")}

    def on_sample(self, time_s, scene):
        contacts = p.getContactPoints(bodyA=self.object_id, bodyB=scene.robot, physicsClientId=scene.client)
        self.samples.append((
            time_s,
            p.getAABB(self.object_id, -1, physicsClientId=scene.client)[0][2],
            any(c[4] in self.fingers for c in contacts),
            p.getNumConstraints(physicsClientId=scene.client),
        ))

    def on_event(self, time_s, name, detail):
        self.events.append((time_s, name, detail))

    def on_end(self, outcome, reason, metrics):
        self.final_position = object_pose(self.scene.client, self.object_id)[0]
        self.ends.append(outcome)


def test_a_success_is_real(quick):
    """Held by contact alone, lifted clear, never let go before the release, at rest in the box."""
    witness = Witness()
    result = run_trial(quick, _spec(quick, 0), [witness])
    assert result.outcome == "success", result.reason
    assert witness.ends == ["success"]
    assert [e[1] for e in witness.events] == list(PHASES) + ["outcome"]
    assert all(s[3] == 0 for s in witness.samples)  # no constraint ever exists in the world
    times = {name: t for t, name, _ in witness.events}
    belt_z = quick.world.conveyor.height_m
    held = [s for s in witness.samples if times["lift"] + 0.5 <= s[0] < times["release"]]
    assert held and all(s[2] for s in held)  # a finger touches it all the way
    assert max(s[1] for s in held) - belt_z > 0.05  # lifted well clear of the belt
    box = quick.world.box
    x, y, z = witness.final_position
    (bx, by, bz), (sx, sy, sz) = box.position_m, box.inner_size_m
    assert abs(x - bx) < sx / 2 and abs(y - by) < sy / 2 and bz - 0.004 < z < bz + sz
    assert result.lift_height_m > quick.task.lift_clear_m
    assert result.peak_contact_force_n > 0 and result.peak_inner_torque_nm > 0


def test_no_attachment_teleport_or_velocity_copy_in_the_task_code():
    """The object is only ever moved by contact: no constraints, resets or velocity copies."""
    for path in TASK_SOURCES:
        text = path.read_text()
        for call in ("createConstraint", "resetBasePositionAndOrientation", "changeConstraint"):
            assert call not in text, f"{path.name} calls {call}"
        # the only velocity set is the belt plate's (scheduled stop) and the spawn's belt matching
        assert text.count("resetBaseVelocity") <= (1 if path.name == "scene.py" else 0), path.name


def test_same_spec_same_result(quick):
    a = run_trial(quick, _spec(quick, 3, seed=9)).row()
    b = run_trial(quick, _spec(quick, 3, seed=9)).row()
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b


def test_zero_pressure_is_missed(quick):
    result = run_trial(_with_task(quick, pressure_pa=0.0), _spec(quick, 0))
    assert result.outcome == "missed", result.reason


def test_weak_grasp_is_dropped(quick):
    """A third of the grasp pressure lifts the stapler, the heaviest object, and loses it."""
    result = run_trial(_with_task(quick, pressure_pa=15000.0), _spec(quick, 3))
    assert result.outcome == "dropped", result.reason


def test_box_moved_away_is_misplaced(quick):
    """The robot releases where the scenario's task says; the box is not there any more."""
    world = quick.world.model_copy(update={"box": quick.world.box.model_copy(update={"position_m": (0.4, -0.3, 0.005)})})
    moved = _with_task(quick, place_xy_m=(0.4, 0.0)).model_copy(update={"world": world})
    result = run_trial(moved, _spec(quick, 0))
    assert result.outcome == "misplaced", result.reason


def test_euler_integrator_diverges(quick):
    witness = Witness()
    robot = quick.robot.model_copy(update={"integrator": "euler"})
    result = run_trial(quick.model_copy(update={"robot": robot}), _spec(quick, 0), [witness])
    assert result.outcome == "diverged", result.reason
    assert witness.ends == ["diverged"] and witness.events[-1][1] == "outcome"


def test_object_gone_at_run_time_is_an_error(quick, tmp_path):
    """The object's files vanish after the scenario was checked: the trial reports an error."""
    folder = tmp_path / "dwarf"
    shutil.copytree(ROOT / "softsim" / "data" / "objects" / "dwarf", folder)
    text = QUICK.read_text().replace("../descriptions/", str(ROOT / "descriptions") + "/")
    text = text.replace("{object: dwarf}", f"{{object: {folder / 'dwarf.urdf'}}}")
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    scenario = load_scenario(path)
    for mesh in folder.glob("*.obj"):
        mesh.unlink()
    result = run_trial(scenario, _spec(scenario, 0))
    assert result.outcome == "error"
    assert "cannot load" in result.reason


@pytest.mark.parametrize("index", [0, 1], ids=["duck_urdf", "hex_prism_stl"])
def test_user_objects_run_with_no_code_change(index):
    """pybullet_data's duck (a URDF) and an STL mesh go through the same task."""
    scenario = load_scenario(ROOT / "scenarios" / "user_objects.yaml")
    result = run_trial(scenario, _spec(scenario, index, seed=0))
    assert result.outcome == "success", result.reason


class VisualShapeCount:
    """Counts the robot's visual meshes at the start; says nothing of ``reads_visuals``."""

    sample_period_s = 1e6

    def on_start(self, info, scene):
        shapes = p.getVisualShapeData(scene.robot, physicsClientId=scene.client)
        self.meshes = sum(shape[2] == p.GEOM_MESH for shape in shapes)

    def on_sample(self, time_s, scene):
        pass

    def on_event(self, time_s, name, detail):
        pass

    def on_end(self, outcome, reason, metrics):
        pass


def test_robot_visuals_load_unless_every_observer_declines_them_and_physics_never_reads_them(quick):
    reader, blind = VisualShapeCount(), VisualShapeCount()
    blind.reads_visuals = False
    seen = run_trial(quick, _spec(quick, 1, seed=4), [reader]).row()
    unseen = run_trial(quick, _spec(quick, 1, seed=4), [blind]).row()
    assert reader.meshes > 0 and blind.meshes == 0  # the arm's meshes: most of the robot's load
    seen.pop("wall_time_s"), unseen.pop("wall_time_s")
    assert seen == unseen


def test_observers_are_told_the_resolved_scenario(quick):
    """Logs carry the resolved scenario as metadata: a trial can be rerun from its log alone."""
    from softsim.task.scenario import dump_scenario
    from softsim.task.trial import trial_info

    info = trial_info(quick, TrialSpec(trial=3, object_index=0, object_name="dwarf", seed=11))
    assert info.metadata["scenario_yaml"] == dump_scenario(quick)
    assert info.seed == 11 and info.trial == 3


def test_a_robot_past_pybullets_link_limit_is_a_clear_error(tmp_path):
    """3 fingers x 50 segments is 156 links after merging: pybullet would load it and then fail
    to read its state mid-trial; the scenario is refused at load, exit 2, with the limit named."""
    from click.testing import CliRunner

    from softsim.cli.main import cli

    text = QUICK.read_text().replace("  description: ../descriptions/pneunet3.yaml",
                                     f"  description: {ROOT / 'descriptions' / 'pneunet3.yaml'}\n"
                                     "  overrides: {segments: 50}")
    scenario = tmp_path / "fifty.yaml"
    scenario.write_text(text)
    result = CliRunner().invoke(cli, ["run", str(scenario), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert "156 links" in result.output and "at most 128" in result.output
    assert "fifty.yaml:" in result.output and "robot.overrides.segments:" in result.output
    assert "Traceback" not in result.output and not (tmp_path / "out" / "trials.csv").exists()


def test_a_description_with_too_many_links_is_refused_at_the_scenario_s_description(tmp_path):
    """No override: the error names robot.description at its line, not an override nobody gave."""
    from click.testing import CliRunner

    from softsim.cli.main import cli

    (tmp_path / "calibration").symlink_to(ROOT / "descriptions" / "calibration")
    description = (ROOT / "descriptions" / "pneunet3.yaml").read_text()
    assert "segments: 10" in description
    (tmp_path / "fine.yaml").write_text(description.replace("segments: 10", "segments: 41"))
    text = QUICK.read_text().replace("  description: ../descriptions/pneunet3.yaml", "  description: fine.yaml")
    (tmp_path / "scenario.yaml").write_text(text)
    result = CliRunner().invoke(cli, ["run", str(tmp_path / "scenario.yaml"), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    line = next(i for i, row in enumerate(text.splitlines(), start=1) if "description: fine.yaml" in row)
    assert f"scenario.yaml:{line}:" in result.output and "robot.description:" in result.output
    assert "129 links" in result.output and "overrides" not in result.output


def test_a_trial_naming_an_object_the_scenario_has_not_is_a_clear_error():
    from softsim.errors import SoftsimError
    from softsim.task.scenario import load_scenario
    from softsim.task.trial import TrialSpec, run_trial

    with pytest.raises(SoftsimError, match="names object 9, and the scenario has 5"):
        run_trial(load_scenario(QUICK), TrialSpec(trial=9, object_index=9, object_name="x", seed=1))


def _description_copy(tmp_path, old: str, new: str, name: str) -> Path:
    """A copy of pneunet3.yaml with one edit, next to the calibration folder it names."""
    (tmp_path / "calibration").symlink_to(ROOT / "descriptions" / "calibration")
    text = (ROOT / "descriptions" / "pneunet3.yaml").read_text()
    assert old in text
    (tmp_path / name).write_text(text.replace(old, new))
    return tmp_path / name


def test_finger_names_with_underscores_are_fingers_in_contact(quick, tmp_path):
    """A finger is its root's subtree, not the text before a name's first '_': fingers named
    f_0.. had no pad contact and their touches were not counted (every grasp 'dropped')."""
    description = _description_copy(tmp_path, "    count: 3 ", "    names: [f_0, f_1, f_2]\n    count: 3 ",
                                    "underscores.yaml")
    scenario = quick.model_copy(update={"robot": quick.robot.model_copy(update={"description": str(description)})})
    result = run_trial(scenario, _spec(scenario, 0))
    assert result.outcome == "success", result.reason


def test_the_rigid_baseline_is_rigid_jaws_that_grasp(tmp_path):
    """scenarios/rigid_baseline.yaml: one rigid jaw per finger on one servo picks the dwarf (a
    rigid gripper is a gripper); the same servos on a 10-segment chain folded into a zigzag on
    contact and missed every object, so a scenario asking for that is refused, saying why."""
    from softsim.errors import SoftsimError

    rigid = load_scenario(ROOT / "scenarios" / "rigid_baseline.yaml")
    assert rigid.robot.overrides.segments == 1 and rigid.robot.overrides.joint_placement == "ends"
    result = run_trial(rigid, _spec(rigid, 0))
    assert result.outcome == "success", result.reason
    chain = (ROOT / "scenarios" / "rigid_baseline.yaml").read_text().replace(
        "  overrides: {segments: 1, joint_placement: ends}\n", "").replace(
        "../descriptions/pneunet3.yaml", str(ROOT / "descriptions" / "pneunet3.yaml"))
    (tmp_path / "chain.yaml").write_text(chain)
    with pytest.raises(SoftsimError, match=r"robot.integrator: the rigid baseline needs one segment per finger"):
        load_scenario(tmp_path / "chain.yaml")


def test_an_observer_failing_at_the_end_keeps_no_other_from_closing(quick):
    """Each observer's on_event and on_end run, then the client closes, though the first raises."""
    class Failing(Witness):
        def on_end(self, outcome, reason, metrics):
            raise OSError("disk full")

    failing, witness = Failing(), Witness()
    with pytest.raises(OSError, match="disk full"):
        run_trial(quick, _spec(quick, 0), observers=[failing, witness])
    assert witness.ends == ["success"] and witness.events[-1][1] == "outcome"
    assert not p.isConnected(physicsClientId=witness.scene.client)
