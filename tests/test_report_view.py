"""softsim view: a clear exit 2 without a display, and the mirror it shows (exercised in a DIRECT client)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p
from click.testing import CliRunner

from softsim.cli.main import cli
from softsim.log import body_frames as bf
from softsim.physics.soft_joints import joint_indices_by_name
from softsim.report.live_view import LiveViewObserver
from softsim.report.snapshots import SnapshotObserver
from test_log_mcap import build_scene, drive

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = str(ROOT / "scenarios" / "conveyor_pick_place.yaml")


def test_view_without_display_exits_2_with_a_message(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    result = CliRunner().invoke(cli, ["view", SCENARIO])
    assert result.exit_code == 2 and "no display" in result.output


def test_view_with_an_unreachable_display_exits_2(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":97")
    result = CliRunner().invoke(cli, ["view", SCENARIO])
    assert result.exit_code == 2 and "cannot open the X display" in result.output


def test_mirror_copies_joint_positions_and_body_poses(tmp_path):
    scene = build_scene(tmp_path)
    viewer_client = p.connect(p.DIRECT)
    try:
        viewer = LiveViewObserver(viewer_client, sample_period_s=0.05, real_time=False)
        drive(scene, viewer, steps=120)
        robot_copy = viewer._copies[0][1]
        name = scene.solver.table.names[3]  # matched by name: the copy's fixed links are merged
        in_copy = joint_indices_by_name(viewer_client, robot_copy)[name]
        in_scene = joint_indices_by_name(scene.client, scene.robot)[name]
        assert p.getJointState(robot_copy, in_copy, physicsClientId=viewer_client)[0] == \
            p.getJointState(scene.robot, in_scene, physicsClientId=scene.client)[0] != 0.0
        assert viewer.outcome.startswith("success")
        frames, dwarf_copy = viewer._copies[-1]
        position, _ = bf.world_poses(scene.client, frames)
        copied = p.getBasePositionAndOrientation(dwarf_copy, physicsClientId=viewer_client)[0]
        assert np.allclose(copied, position[0], atol=1e-6)
    finally:
        p.disconnect(viewer_client)
        p.disconnect(scene.client)


def test_snapshot_observer_renders_a_frame_per_event(tmp_path):
    scene = build_scene(tmp_path)
    try:
        observer = SnapshotObserver(width_px=160, height_px=120, frame_period_s=0.25)
        drive(scene, observer, steps=240)
    finally:
        p.disconnect(scene.client)
    assert [f.label for f in observer.event_frames] == ["approach", "release"]
    assert len(observer.animation_frames) == 4
    rgb = observer.event_frames[-1].rgb
    assert rgb.shape == (120, 160, 3) and rgb.std() > 5.0  # a picture, not a blank
