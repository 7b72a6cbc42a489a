"""MCAP trial logs: every channel read back with mcap and Foxglove's decoders, checked against the simulation.

The scene is built here from the shipped description and world parts (robot, conveyor, box, one
object), and a small loop drives the observer in the order the trial loop does (on_start,
on_sample per sample period, on_event, on_end from a ``finally``, the client still connected);
a few tests run real trials (``run_trial``, ``run_batch``) for what only the trial loop shows.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import importlib.metadata
import io
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
import foxglove.messages as fm
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory

import softsim
from softsim.description.compiler import compile_file, write_urdf
from softsim.errors import SoftsimError
from softsim.log import body_frames as bf
from softsim.log import mcap_log
from softsim.log import protobuf_wire as wire
from softsim.log.colour_scale import ColourScale
from softsim.log.mcap_log import McapTrialLogger
from softsim.log.mcap_read import read_trial_log
from softsim.physics.guard import Diverged
from softsim.physics.soft_joints import build_table, link_indices_by_name, movable_joints
from softsim.physics.solver import SoftJointSolver, SolverSettings
from softsim.task.batch import run_batch
from softsim.task.observer import SceneView, TrialInfo, sample_steps
from softsim.task.scenario import load_scenario
from softsim.task.trial import TrialSpec, run_trial
from softsim.world.box import Box, BoxSpec
from softsim.world.conveyor import Conveyor, ConveyorSpec
from softsim.quiet_output import STDOUT_FD, silenced
from softsim.world.objects import load_library, spawn

ROOT = Path(__file__).resolve().parents[1]
DT_S = 1.0 / 240.0
PRESSURE_PA = 30000.0
TOPICS = {"/tf", "/scene", "/joint_states", "/pressure", "/events"}


def build_scene(urdf_dir: Path, integrator: str = "scaled") -> SceneView:
    """Robot (pneunet3) over a conveyor carrying the dwarf, and a box, in a fresh DIRECT client."""
    compiled = compile_file(ROOT / "descriptions" / "pneunet3.yaml")
    urdf = write_urdf(compiled, urdf_dir / "pneunet3.urdf")
    client = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    p.setTimeStep(DT_S, physicsClientId=client)
    with silenced(STDOUT_FD):
        robot = p.loadURDF(str(urdf), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                           physicsClientId=client)
    table = build_table(client, robot, compiled.soft_joints, compiled.channels)
    solver = SoftJointSolver(client, table, SolverSettings(integrator=integrator, dt_s=DT_S))
    conveyor = Conveyor(client, ConveyorSpec(length_m=1.0, width_m=0.3, height_m=0.1, belt_speed_m_s=0.05,
                                             centre_xy_m=(0.4, 0.0), episode_duration_s=5.0))
    box = Box(client, BoxSpec(inner_size_m=(0.2, 0.2, 0.1), position_m=(0.0, 0.5, 0.0)))
    dwarf = spawn(client, load_library()["dwarf"], (0.3, 0.0, 0.1))
    link_names = {index: name for name, index in link_indices_by_name(client, robot).items()}
    return SceneView(client, robot, solver, compiled, {"dwarf": dwarf},
                     {"conveyor": conveyor.frame_id, "belt": conveyor.belt_id, "box": box.body_id}, link_names)


def drive(scene: SceneView, observer, steps: int, record=None, fail_at_step: int | None = None,
          end: bool = True) -> None:
    """Step the scene under ``observer`` as the trial loop does; ``record(i, scene)`` sees each
    sample's state: the start state (the logger's first sample), then each ``on_sample``'s."""
    info = TrialInfo(trial=0, object_name="dwarf", seed=7, scenario_name="log_test",
                     metadata={"scenario_yaml": "name: log_test\nseed: 7\n"})
    if record is not None:
        record(0, scene)
    observer.on_start(info, scene)
    outcome, reason = "error", "interrupted"
    next_sample_s = observer.sample_period_s
    sample = 1
    try:
        scene.solver.channels.command([PRESSURE_PA] * 3)
        observer.on_event(0.0, "approach", "pressure command 30 kPa")
        for step in range(steps):
            if fail_at_step is not None and step == fail_at_step:
                raise Diverged("test divergence", scene.solver.time_s, scene.solver.table.names[0])
            scene.solver.step()
            if scene.solver.time_s >= next_sample_s - 1e-12:
                observer.on_sample(scene.solver.time_s, scene)
                if record is not None:
                    record(sample, scene)
                sample += 1
                next_sample_s += observer.sample_period_s
        observer.on_event(scene.solver.time_s, "release", "pressure off")
        outcome, reason = "success", "placed in the box"
    except Diverged as error:
        outcome, reason = "diverged", str(error)
    finally:
        if end:
            observer.on_end(outcome, reason, {"sim_time_s": scene.solver.time_s})


def read_all(path: Path):
    """Every message of the file decoded: protobuf with Foxglove's decoders, JSON with json."""
    messages = {topic: [] for topic in TOPICS}
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "json":
                decoded = json.loads(message.data)
            else:
                decoded = DecoderFactory().decoder_for(channel.message_encoding, schema)(message.data)
            messages[channel.topic].append((message.log_time, schema, decoded))
        metadata = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
        summary = reader.get_summary()
    return messages, metadata, summary


@pytest.fixture(scope="module")
def logged_trial(tmp_path_factory):
    """A 1 s trial logged at 30 Hz, with the simulation's own values recorded at each sample
    (the start state at t = 0, then 30 samples, the last at the end: no extra end sample)."""
    folder = tmp_path_factory.mktemp("log")
    scene = build_scene(folder)
    logger = McapTrialLogger(folder / "trial_0000.mcap", sample_period_s=1.0 / 30.0)
    expected = []
    segment_link = int(scene.solver.table.joint_index[5])

    def record(sample, view):
        state = p.getLinkState(view.robot, segment_link, computeForwardKinematics=True,
                               physicsClientId=view.client)
        expected.append({
            "segment_pose": (np.array(state[4]), np.array(state[5])),
            "elastic_torque": view.solver.elastic_torque().copy(),
            "pressure_pa": view.solver.channels.pressure_pa.copy(),
            "contacts": [(c[6], c[7], c[9]) for c in p.getContactPoints(physicsClientId=view.client) if c[9] > 0.0],
        })

    drive(scene, logger, steps=240, record=record)
    yield scene, logger, expected, segment_link
    p.disconnect(scene.client)


def test_every_channel_is_written_with_foxglove_schemas(logged_trial):
    scene, logger, expected, _ = logged_trial
    messages, metadata, summary = read_all(logger.path)
    assert set(messages) == TOPICS and all(messages[t] for t in TOPICS)
    schema_names = {t: messages[t][0][1].name for t in TOPICS}
    assert schema_names == {"/tf": "foxglove.FrameTransforms", "/scene": "foxglove.SceneUpdate",
                            "/joint_states": "foxglove.JointStates", "/pressure": "softsim.ChannelPressures",
                            "/events": "foxglove.Log"}
    samples = len(expected)
    assert samples == logger.samples_written == 1 + 30  # the start state and 30 periodic samples
    for topic in ("/tf", "/scene", "/joint_states", "/pressure"):
        assert len(messages[topic]) == samples
    assert summary is not None and summary.statistics.message_count == 4 * samples + len(messages["/events"])


def test_tf_holds_every_link_and_object_and_a_segment_pose(logged_trial):
    scene, logger, expected, segment_link = logged_trial
    messages, _, _ = read_all(logger.path)
    robot_links = p.getNumJoints(scene.robot, physicsClientId=scene.client) + 1
    assert robot_links == scene.compiled.link_count
    bodies = set(scene.world_bodies())
    for k in (0, 17, len(expected) - 1):  # the finger bends: each sample has its own pose
        transforms = {t.child_frame_id: t for t in messages["/tf"][k][2].transforms}
        assert len(transforms) == len(messages["/tf"][k][2].transforms) == robot_links + len(bodies)
        assert bodies <= set(transforms)
        assert all(transforms[name].parent_frame_id == "world" for name in bodies)
        # Compose the chain from the segment up to the world with pybullet's own transform maths.
        frame = scene.link_names[segment_link]
        position, orientation = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)
        while frame != "world":
            t = transforms[frame]
            position, orientation = p.multiplyTransforms(
                (t.translation.x, t.translation.y, t.translation.z),
                (t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w), position, orientation)
            frame = t.parent_frame_id
        true_position, true_orientation = expected[k]["segment_pose"]
        assert np.allclose(position, true_position, atol=1e-6)
        assert abs(abs(np.dot(orientation, true_orientation)) - 1.0) < 1e-6  # pybullet rounds to float32
        assert messages["/tf"][k][0] == round(k * DT_S * 8 * 1e9)  # t = 0, then 240 Hz sampled at 30 Hz
    assert not np.allclose(expected[0]["segment_pose"][0], expected[-1]["segment_pose"][0], atol=1e-4)


def test_every_element_is_stamped_with_its_sample_time(logged_trial):
    # the timestamp's encoded size changes with the time (sec 0 left out, nsec 0 left out, 4 or 5
    # bytes of nsec); the logger lays out /tf and /scene once per size, so cover each size
    _, logger, _, _ = logged_trial
    messages, _, _ = read_all(logger.path)
    nsec = [log_time % 1_000_000_000 for log_time, _, _ in messages["/tf"]]
    assert 0 in nsec and any(0 < n < 2**28 for n in nsec) and any(n >= 2**28 for n in nsec)
    seconds = {log_time // 1_000_000_000 for log_time, _, _ in messages["/tf"]}
    assert seconds == {0, 1}
    for topic, elements in (("/tf", "transforms"), ("/scene", "entities")):
        for log_time, _, message in messages[topic]:
            stamps = {(e.timestamp.seconds, e.timestamp.nanos) for e in getattr(message, elements)}
            assert stamps == {divmod(log_time, 1_000_000_000)}
    for log_time, _, message in messages["/joint_states"]:
        assert (message.timestamp.seconds, message.timestamp.nanos) == divmod(log_time, 1_000_000_000)


def test_joint_states_pressure_and_inner_force_match_the_solver(logged_trial):
    scene, logger, expected, _ = logged_trial
    messages, metadata, _ = read_all(logger.path)
    table = scene.solver.table
    for k in (0, 12, len(expected) - 1):
        joints = {j.name: j for j in messages["/joint_states"][k][2].joints}
        assert len(joints) == scene.compiled.arm_joint_count + scene.compiled.soft_joint_count
        effort = np.array([joints[name].effort for name in table.names])
        assert np.allclose(effort, expected[k]["elastic_torque"], rtol=0, atol=1e-15)
        pressure = messages["/pressure"][k][2]["pressure_pa"]
        assert np.allclose([pressure[c.name] for c in table.channels], expected[k]["pressure_pa"], rtol=1e-12)
    assert expected[-1]["pressure_pa"][0] > 0.9 * PRESSURE_PA
    assert np.max(np.abs(expected[-1]["elastic_torque"])) > 0.0
    log = read_trial_log(logger.path)
    assert log.complete and log.outcome == "success"
    assert np.allclose(log.efforts_of(table.names)[-1], expected[-1]["elastic_torque"], atol=1e-15)


def test_colour_scale_is_in_the_file_and_colours_the_segments(logged_trial):
    scene, logger, expected, _ = logged_trial
    messages, metadata, _ = read_all(logger.path)
    record = metadata["inner_force_colour_scale"]
    assert record["unit"] == "N m" and record["colormap"] == "viridis"
    scale = ColourScale.from_metadata(record)
    assert scale == logger.colour_scale and scale.min_nm == 0.0 and scale.max_nm > 0.0
    table = scene.solver.table
    seen = set()
    for k in range(len(expected)):  # the colours change while the pressure rises: every sample has its own
        entities = {e.id: e for e in messages["/scene"][k][2].entities}
        assert "inner_force_colour_bar" in entities and "contacts" in entities
        for dof in (0, 4, 9):  # finger 0, one bend DOF per segment
            link_name = scene.link_names[int(table.joint_index[dof])]
            cube = entities[f"robot/{link_name}"].cubes[0]
            colour = (cube.color.r, cube.color.g, cube.color.b, cube.color.a)
            assert np.allclose(colour, scale.rgba(abs(expected[k]["elastic_torque"][dof])), atol=1e-6)
            seen.add((dof, colour))
    assert len(seen) > 3 * 5  # several colours per segment
    assert entities["object/dwarf"].models and entities["object/dwarf"].models[0].url.startswith("file://")
    assert entities["box"].cubes and len(entities["box"].cubes) == 5


def test_an_object_named_like_the_box_or_a_robot_link_keeps_its_own_frame(tmp_path):
    scene = build_scene(tmp_path)
    dwarf = scene.object_ids["dwarf"]
    for name in ("box", "link6", "world"):
        view = dataclasses.replace(scene, object_ids={name: dwarf})
        logger = McapTrialLogger(tmp_path / f"{name}.mcap", sample_period_s=0.1)
        drive(view, logger, steps=24)
        messages, _, _ = read_all(logger.path)
        children = [t.child_frame_id for t in messages["/tf"][0][2].transforms]
        assert len(children) == len(set(children))          # no frame written twice
        assert {"box", f"object/{name}"} <= set(children)    # the container is still there
    p.disconnect(physicsClientId=scene.client)


def test_contact_arrows_match_the_contact_points(logged_trial):
    _, logger, expected, _ = logged_trial
    messages, _, _ = read_all(logger.path)
    assert any(sample["contacts"] for sample in expected)
    for k, sample in enumerate(expected):
        entities = {e.id: e for e in messages["/scene"][k][2].entities}
        arrows = entities["contacts"].arrows
        assert len(arrows) == len(sample["contacts"])
        for arrow, (point, normal, force) in zip(arrows, sample["contacts"]):
            position = arrow.pose.position
            assert (position.x, position.y, position.z) == point
            q = arrow.pose.orientation
            x_axis = p.getMatrixFromQuaternion((q.x, q.y, q.z, q.w))[0::3]
            assert np.allclose(x_axis, np.array(normal) / np.linalg.norm(normal), atol=1e-12)
            assert arrow.shaft_length + arrow.head_length == pytest.approx(0.01 * force, rel=1e-12)
            assert (arrow.shaft_diameter, arrow.head_diameter, arrow.color.r) == (0.002, 0.005, 0.9)


@functools.cache  # one decoder per type, so that messages decoded by it compare equal
def decoder(message_type):
    """The decoder of the protobuf schema foxglove-sdk gives ``message_type``."""
    schema = message_type.get_schema()
    return DecoderFactory().decoder_for("protobuf", Schema(id=1, name=schema.name, encoding=schema.encoding,
                                                           data=schema.data))


def decode(message_type, data: bytes):
    return decoder(message_type)(data)


def test_hand_laid_messages_encode_as_foxglove_sdk_does():
    # bytes equal where no value is 0 (foxglove-sdk leaves a 0 out, the templates write it); the same message if 0
    stamp = fm.Timestamp(sec=1, nsec=300_000_000)
    stamp_field = fm.FrameTransform(timestamp=stamp).encode()
    shapes = [mcap_log._Shape(kind, (0.1, 0.2, 0.3), (0.5, 0.5, 0.5, 0.5), (0.4, 0.5, 0.6), (0.1, 0.2, 0.3, 0.4),
                              "file:///m.stl" if kind == "model" else "")
              for kind in ("model", "cylinder", "cube", "sphere", "cube")]
    segment = mcap_log._LinkEntity("robot/seg", "seg", shapes, segment=0)
    body = mcap_log._segment_body(segment)
    for rgba in ((0.25, 0.5, 0.75, 1.0), (0.0, 0.5, 0.0, 1.0)):
        colour = fm.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
        sdk = {"cubes": [], "spheres": [], "cylinders": [], "models": []}
        for shape in shapes:
            sdk[mcap_log._PRIMITIVE_FIELDS[shape.kind][0]].append(mcap_log._primitive(shape, colour))
        want = fm.SceneUpdate(entities=[fm.SceneEntity(timestamp=stamp, frame_id="seg", id="robot/seg",
                                                       frame_locked=True, **sdk)]).encode()
        got = wire.Template(wire.submessage(2, [wire.Stamp(len(stamp_field)), *body])).fill([rgba] * 5, stamp_field)
        assert decode(fm.SceneUpdate, got) == decode(fm.SceneUpdate, want)
        assert (got == want) == (0.0 not in rgba)
    for values in ([0.1, -0.2, 0.3, 0.5, -0.5, 0.5, 0.5], [0.0, -0.0, 0.3, 0.0, 0.0, 0.0, 1.0]):
        want = fm.FrameTransforms(transforms=[fm.FrameTransform(
            timestamp=stamp, parent_frame_id="world", child_frame_id="box",
            translation=fm.Vector3(x=values[0], y=values[1], z=values[2]),
            rotation=fm.Quaternion(x=values[3], y=values[4], z=values[5], w=values[6]))]).encode()
        frames = bf.FrameTree((), ("box",), ("world",), np.array([-1]))
        [transform] = mcap_log._transform_bodies(frames)
        template = wire.Template(wire.submessage(1, [wire.Stamp(len(stamp_field)), *transform]))
        got = template.fill(wire.positive_zero(np.array(values)), stamp_field)  # as the logger fills it
        assert decode(fm.FrameTransforms, got) == decode(fm.FrameTransforms, want)
        assert (got == want) == (0.0 not in values)
    joints = [("a", 0.0, -1.5, 2.0), ("b", 1e-300, 0.0, -0.0)]  # optional fields: foxglove-sdk writes 0 too
    want = fm.JointStates(timestamp=stamp, joints=[fm.JointState(name=n, position=q, velocity=v, effort=e)
                                                   for n, q, v, e in joints]).encode()
    got = stamp_field + mcap_log._joints_template(["a", "b"]).fill([j[1:] for j in joints])
    assert got == want
    arrow = dict(shaft_diameter=0.002, head_diameter=0.005, color=fm.Color(r=0.9, g=0.1, b=0.1, a=1.0))
    values = [(0.1, 0.2, -0.0, 0.0, 0.6, 0.0, 0.8, 0.04, 0.01), (1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 0.9, 0.4, 0.1)]
    arrows = [fm.ArrowPrimitive(pose=fm.Pose(position=fm.Vector3(x=v[0], y=v[1], z=v[2]),
                                             orientation=fm.Quaternion(x=v[3], y=v[4], z=v[5], w=v[6])),
                                shaft_length=v[7], head_length=v[8], **arrow) for v in values]
    got = wire.Template(mcap_log._arrow_parts() * 2).fill(wire.positive_zero(np.array(values)))
    assert decode(fm.SceneEntity, got) == decode(fm.SceneEntity, fm.SceneEntity(arrows=arrows).encode())
    assert wire.Template(mcap_log._arrow_parts()).fill(values[1]) == fm.SceneEntity(arrows=arrows[1:]).encode()
    assert len(wire.varint(300)) == 2 and wire.varint(300) == bytes([0xAC, 0x02])


def test_metadata_states_the_sample_period_the_trial_samples_at(tmp_path):
    scene = build_scene(tmp_path)
    for asked_s, stated_s in ((1.0 / 7.0, 34 * DT_S), (1e-3, DT_S), (0.0, DT_S)):
        logger = McapTrialLogger(tmp_path / f"{asked_s}.mcap", sample_period_s=asked_s)
        drive(scene, logger, steps=2)
        _, metadata, _ = read_all(logger.path)
        assert float(metadata["softsim"]["sample_period_s"]) == stated_s
        assert sample_steps(asked_s, DT_S) * DT_S == stated_s   # the period the trial loop uses
    p.disconnect(physicsClientId=scene.client)


def test_metadata_and_outcome_event(logged_trial):
    scene, logger, expected, _ = logged_trial
    messages, metadata, _ = read_all(logger.path)
    assert metadata["softsim"]["version"] == softsim.__version__
    assert metadata["softsim"]["seed"] == "7" and metadata["softsim"]["object"] == "dwarf"
    assert metadata["scenario"]["scenario_yaml"].startswith("name: log_test")
    assert metadata["outcome"]["outcome"] == "success"
    events = [m[2].message for m in messages["/events"]]
    assert events[0].startswith("approach") and events[-1] == "outcome: success: placed in the box"


def test_diverged_trial_leaves_a_complete_readable_file(tmp_path):
    scene = build_scene(tmp_path)
    try:
        logger = McapTrialLogger(tmp_path / "diverged.mcap", sample_period_s=0.0)
        drive(scene, logger, steps=240, fail_at_step=50)
    finally:
        p.disconnect(scene.client)
    messages, metadata, summary = read_all(logger.path)
    assert summary is not None and summary.chunk_indexes  # the summary was written
    assert len(messages["/joint_states"]) == 1 + 50  # the start state, then every step (the last is the end state)
    assert metadata["outcome"]["outcome"] == "diverged"
    last = messages["/events"][-1][2]
    assert last.message.startswith("outcome: diverged") and last.level == 4  # ERROR
    assert read_trial_log(logger.path).complete


def test_real_divergence_of_the_euler_baseline_is_logged(tmp_path):
    scene = build_scene(tmp_path, integrator="euler")
    try:
        logger = McapTrialLogger(tmp_path / "euler.mcap", sample_period_s=0.0)
        drive(scene, logger, steps=2400)
    finally:
        p.disconnect(scene.client)
    log = read_trial_log(logger.path)
    assert log.complete and log.outcome == "diverged"
    assert log.events[-1][1].startswith("outcome: diverged")


def movable_joint_states(scene: SceneView) -> np.ndarray:
    """Position, velocity of every movable joint of the robot (the log's joint order), from pybullet."""
    states = p.getJointStates(scene.robot, movable_joints(scene.client, scene.robot), physicsClientId=scene.client)
    return np.array([(s[0], s[1]) for s in states])


def test_start_and_end_states_are_logged_off_the_period_grid(tmp_path):
    # 250 steps at 240 Hz sampled every 8 steps: periodic samples at steps 8 ... 248, the trial ends at 250
    scene = build_scene(tmp_path)
    try:
        logger = McapTrialLogger(tmp_path / "ends.mcap", sample_period_s=1.0 / 30.0)
        start = movable_joint_states(scene)
        drive(scene, logger, steps=250)
        end, end_time_s = movable_joint_states(scene), scene.solver.time_s
        end_torque, end_pressure = scene.solver.elastic_torque(), scene.solver.channels.pressure_pa.copy()
    finally:
        p.disconnect(scene.client)
    messages, metadata, _ = read_all(logger.path)
    grid = [round(k * 8 * DT_S * 1e9) for k in range(1, 32)]
    for topic in ("/tf", "/scene", "/joint_states", "/pressure"):
        assert [t for t, _, _ in messages[topic]] == [0, *grid, round(end_time_s * 1e9)], topic
    assert logger.samples_written == 1 + 31 + 1
    assert float(metadata["softsim"]["sample_period_s"]) == 8 * DT_S  # the period is still the period
    assert "off the period grid" in metadata["softsim"]["samples"]
    log = read_trial_log(logger.path)
    assert np.array_equal(log.joint_position[0], start[:, 0]) and np.array_equal(log.joint_velocity[0], start[:, 1])
    assert np.array_equal(log.joint_position[-1], end[:, 0]) and np.array_equal(log.joint_velocity[-1], end[:, 1])
    assert not np.allclose(log.joint_position[-1], log.joint_position[-2], rtol=0, atol=1e-9)  # a state of its own
    assert np.array_equal(log.efforts_of(scene.solver.table.names)[-1], end_torque)
    assert [log.pressure_pa[c.name][-1] for c in scene.solver.table.channels] == end_pressure.tolist()
    assert log.time_s[0] == 0.0 and log.time_s[-1] == pytest.approx(end_time_s, abs=1e-9)


def test_the_state_a_trial_diverged_in_is_logged(tmp_path):
    # euler diverges in the first step here, long before the first 30 Hz sample
    scene = build_scene(tmp_path, integrator="euler")
    try:
        logger = McapTrialLogger(tmp_path / "euler.mcap", sample_period_s=1.0 / 30.0)
        drive(scene, logger, steps=2400)
        diverged, diverged_at_s = movable_joint_states(scene), scene.solver.time_s
    finally:
        p.disconnect(scene.client)
    log = read_trial_log(logger.path)
    assert log.complete and log.outcome == "diverged"
    assert 0.0 < diverged_at_s < 1.0 / 30.0
    assert log.time_s.tolist() == [0.0, pytest.approx(diverged_at_s, abs=1e-9)]
    np.testing.assert_array_equal(log.joint_position[-1], diverged[:, 0])  # as pybullet holds it (NaN too)
    np.testing.assert_array_equal(log.joint_velocity[-1], diverged[:, 1])
    assert np.abs(log.joint_velocity[-1]).max() > 1000.0  # past the guard's bound: the state it diverged in


def test_an_end_state_pybullet_cannot_give_is_said_and_the_file_still_closes(tmp_path):
    scene = build_scene(tmp_path)
    logger = McapTrialLogger(tmp_path / "lost.mcap", sample_period_s=1.0 / 30.0)
    drive(scene, logger, steps=20, end=False)  # samples at 0, 8 and 16 steps; the end (20) is off the grid
    p.disconnect(scene.client)
    logger.on_end("error", "client lost", {})
    log = read_trial_log(logger.path)
    assert log.complete and log.outcome == "error" and len(log.time_s) == 3
    assert any(message.startswith("end state not logged: pybullet") for _, message in log.events)


@pytest.fixture(scope="module")
def quick_scenario():
    return load_scenario(ROOT / "scenarios" / "quick.yaml")


@pytest.fixture(scope="module")
def logged_batch(quick_scenario, tmp_path_factory):
    """One real trial (quick, the dwarf) run by ``run_batch``, logged as ``softsim run`` logs it."""
    scenario = quick_scenario.model_copy(update={
        "objects": quick_scenario.objects[:1],
        "logging": quick_scenario.logging.model_copy(update={"mcap_trials": "all"})})
    out = tmp_path_factory.mktemp("batch")
    run_batch(scenario, out, progress=False, trials=1)
    [row] = list(csv.DictReader(io.StringIO((out / "trials.csv").read_text())))
    return out, row, read_trial_log(out / "logs" / "0.mcap")


def test_a_real_trial_is_logged_from_t0_to_the_end_trials_csv_gives(logged_batch):
    _, row, log = logged_batch
    assert log.complete and log.outcome == row["outcome"]
    end_s = float(row["sim_time_s"])  # 6 significant digits
    for times in (log.time_s, log.pressure_time_s):
        assert times[0] == 0.0 and times[-1] == pytest.approx(end_s, rel=1e-5)
    assert end_s - log.time_s[-2] < float(log.metadata["softsim"]["sample_period_s"]) + 1e-9


def test_a_real_diverged_trial_logs_the_state_it_diverged_in(quick_scenario, tmp_path):
    robot = quick_scenario.robot.model_copy(update={"integrator": "euler"})
    scenario = quick_scenario.model_copy(update={"robot": robot})
    logger = McapTrialLogger(tmp_path / "euler.mcap", sample_period_s=1.0 / 30.0)
    result = run_trial(scenario, TrialSpec(0, 0, scenario.object_labels[0], 5), [logger])
    assert result.outcome == "diverged" and result.sim_time_s < 1.0 / 30.0
    log = read_trial_log(logger.path)
    dt_s = scenario.robot.dt_s  # the trial loop samples after its first step, then every period
    assert log.time_s.tolist() == [0.0, pytest.approx(dt_s, abs=1e-9), pytest.approx(result.sim_time_s, abs=1e-9)]
    assert np.abs(log.joint_velocity[-1]).max() > 1000.0


def test_a_batch_log_names_its_versions_and_inputs_and_reruns_to_the_same_row(logged_batch, tmp_path):
    out, row, log = logged_batch
    record = log.metadata["softsim"]
    first_line = (out / "scenario.yaml").read_text().splitlines()[0]
    assert first_line.startswith(f"# inputs sha256 {record['inputs_sha256']}: ")
    assert record["version"] == softsim.__version__
    assert record["pybullet_version"] == importlib.metadata.version("pybullet")
    assert record["numpy_version"] == np.__version__ and record["python_version"] == platform.python_version()
    assert set(log.metadata["scenario"]) == {"object", "integrator", "scenario_yaml"}
    # the log alone reruns the trial, as docs/logging.md says
    path = tmp_path / "from_log.yaml"
    path.write_text(log.metadata["scenario"]["scenario_yaml"])
    scenario = load_scenario(path)
    spec = TrialSpec(int(record["trial"]), scenario.object_labels.index(record["object"]), record["object"],
                     int(record["seed"]))
    again = run_trial(scenario, spec).row()
    expected = dict(row)
    del again["wall_time_s"], expected["wall_time_s"]
    assert again == expected


def test_a_logger_made_directly_writes_no_inputs_fingerprint_unless_given(tmp_path):
    scene = build_scene(tmp_path)
    try:
        for given in (None, "ab" * 32):
            logger = McapTrialLogger(tmp_path / f"{given}.mcap", sample_period_s=0.0, inputs_sha256=given)
            drive(scene, logger, steps=1)
            record = read_trial_log(logger.path).metadata["softsim"]
            assert record.get("inputs_sha256") == given and record["pybullet_version"]
    finally:
        p.disconnect(scene.client)


def write_and_die(folder: str) -> None:
    """Log 60 samples in small chunks, then end the process without on_end (as a kill would)."""
    scene = build_scene(Path(folder))
    logger = McapTrialLogger(Path(folder) / "killed.mcap", sample_period_s=0.0, chunk_size_bytes=16 * 1024)
    drive(scene, logger, steps=60, end=False)
    os._exit(1)


def test_log_of_a_killed_process_is_readable_up_to_its_last_chunk(tmp_path):
    code = f"import sys; sys.path.insert(0, {str(ROOT / 'tests')!r}); import test_log_mcap as t; t.write_and_die({str(tmp_path)!r})"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, cwd=ROOT)
    assert result.returncode == 1, result.stderr.decode()[-2000:]
    log = read_trial_log(tmp_path / "killed.mcap")
    assert not log.complete and log.outcome is None
    assert 10 <= len(log.time_s) <= 1 + 60
    assert log.metadata["softsim"]["version"] == softsim.__version__
    assert log.events and log.events[0][1].startswith("approach")


def test_logger_rejects_a_negative_sample_period(tmp_path):
    with pytest.raises(ValueError):
        McapTrialLogger(tmp_path / "x.mcap", sample_period_s=-1.0)


def test_a_torn_file_yields_its_whole_records(logged_trial):
    _, logger, expected, _ = logged_trial
    torn = logger.path.with_name("torn.mcap")
    data = logger.path.read_bytes()
    torn.write_bytes(data[: len(data) // 2])
    log = read_trial_log(torn)
    assert not log.complete
    assert 0 < len(log.time_s) < len(expected)
    assert np.allclose(log.time_s, read_trial_log(logger.path).time_s[: len(log.time_s)])


@pytest.mark.parametrize("name, content", [("trial.py", b"print('not a log')\n"), ("x.mcap", b"")])
def test_a_file_that_is_not_mcap_is_an_error_at_the_file(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(SoftsimError, match="not an MCAP file") as error:
        read_trial_log(path)
    assert error.value.location.file == path


def test_efforts_of_an_unknown_joint_names_it_and_known_joints(logged_trial):
    _, logger, _, _ = logged_trial
    log = read_trial_log(logger.path)
    with pytest.raises(SoftsimError, match="f9_s0_bend") as error:
        log.efforts_of(["f9_s0_bend"])
    assert log.joint_names[0] in str(error.value)
    assert str(logger.path) in str(error.value)
