"""One MCAP file per trial, in Foxglove's own schemas, so Foxglove shows it with no set-up.

Channels (protobuf schemas from foxglove-sdk unless stated):

- ``/tf`` (``foxglove.FrameTransforms``): every link frame of the robot and every object and
  static body (conveyor frame, belt, box, floor), each in its parent frame (see
  :mod:`softsim.log.body_frames`); the root is ``world``.
- ``/scene`` (``foxglove.SceneUpdate``): every visual shape of every body, frame-locked to its
  link frame (meshes as model primitives referencing the mesh file by ``file://`` URL, boxes,
  spheres, cylinders as primitives); finger segments as cubes coloured by inner force on the
  file's colour scale; contact points as red arrows along the contact normal (the force on
  body A), ``CONTACT_ARROW_M_PER_N`` long per newton of normal force; and a colour bar
  (entity ``inner_force_colour_bar``) labelled in N m.
- ``/joint_states`` (``foxglove.JointStates``): position (rad, m), velocity and effort of every
  movable joint; the effort of a soft joint is the solver's elastic torque (N m, N for
  stretch), of an arm joint the torque pybullet applied.
- ``/pressure`` (JSON, with a JSON schema): ``pressure_pa`` and ``command_pa`` per channel.
- ``/events`` (``foxglove.Log``): ``"<phase>: <detail>"`` at each task event, and
  ``"outcome: <outcome>: <reason>"`` (from the trial's ``outcome`` event, or written by
  ``on_end`` if there was none) at level INFO for success, WARNING for a failed task, ERROR
  for divergence or an error.

Metadata records: ``softsim`` (version, trial, object, seed, scenario name, robot, sample
period), ``soft_joints`` (names, DOFs, fingers and segments, comma-separated), ``scenario`` (the trial's ``TrialInfo.metadata``: resolved scenario and versions),
``inner_force_colour_scale`` (see :mod:`softsim.log.colour_scale`) and, at the end,
``outcome`` (outcome, reason and the trial's metrics).

Log time is simulated time (ns from the trial's start). The file is written in zstd chunks of
``chunk_size_bytes`` and flushed after every sample, so if the process dies between samples
everything up to the last closed chunk is on disk and readable (``read_trial_log`` reads such
a file); ``on_end``, which the trial loop calls also on divergence and Ctrl-C, writes the
summary and closes the file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import foxglove.messages as fm
import numpy as np
import pybullet as p
from mcap.writer import CompressionType, Writer

import softsim
from softsim.log import body_frames as bf
from softsim.log.colour_scale import METADATA_NAME as COLOUR_SCALE_METADATA
from softsim.log.colour_scale import ROTATIONAL_DOFS, ColourScale, full_pressure_torque_scale
from softsim.physics.soft_joints import movable_joints
from softsim.task.observer import SceneView, TrialInfo

DEFAULT_SAMPLE_PERIOD_S = 1.0 / 30.0
DEFAULT_CHUNK_SIZE_BYTES = 128 * 1024
CONTACT_ARROW_M_PER_N = 0.01
CONTACT_RGBA = (0.9, 0.1, 0.1, 1.0)
PLANE_SIZE_M = 10.0
COLOUR_BAR_STEPS = 10
COLOUR_BAR_STEP_M = 0.02
OUTCOME_LEVELS = {"success": fm.LogLevel.Info, "diverged": fm.LogLevel.Error, "error": fm.LogLevel.Error}
PRESSURE_SCHEMA = {
    "title": "softsim.ChannelPressures",
    "description": "Pressure of each air channel of the gripper, Pa",
    "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"},
                                                       "nsec": {"type": "integer"}}},
        "pressure_pa": {"type": "object", "additionalProperties": {"type": "number"}},
        "command_pa": {"type": "object", "additionalProperties": {"type": "number"}},
    },
}


@dataclass
class _Shape:
    """One visual shape, in the frame of the link that carries it."""

    kind: str  # cube, sphere, cylinder, model
    position_m: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float]
    size_m: tuple[float, float, float]  # extents; scale for a model
    rgba: tuple[float, float, float, float]
    url: str = ""


@dataclass
class _LinkEntity:
    """The shapes of one link, drawn as one scene entity; ``segment`` indexes the inner forces."""

    entity_id: str
    frame_id: str
    shapes: list[_Shape] = field(default_factory=list)
    segment: int = -1


@dataclass(frozen=True)
class _Segments:
    """Which soft DOFs make up each finger segment, and the link that carries its box."""

    links: tuple[int, ...]  # pybullet link index of each segment's body
    dof_segment: np.ndarray  # segment number of each rotational soft DOF
    rotational: np.ndarray  # soft DOF indices that are rotational

    def inner_force_nm(self, elastic_torque: np.ndarray) -> np.ndarray:
        """Largest |elastic torque| over each segment's rotational DOFs, N m."""
        force = np.zeros(len(self.links))
        np.maximum.at(force, self.dof_segment, np.abs(elastic_torque[self.rotational]))
        return force


class McapTrialLogger:
    """A trial observer that writes the trial to one MCAP file (see the module docstring).

    ``sample_period_s`` is simulated time between samples (0: every step);
    ``colour_scale`` defaults to :func:`~softsim.log.colour_scale.full_pressure_torque_scale`
    of the trial's solver; ``colour_bar_position_m`` is where the bar stands in the world.
    """

    def __init__(self, path: str | Path, sample_period_s: float = DEFAULT_SAMPLE_PERIOD_S,
                 colour_scale: ColourScale | None = None,
                 colour_bar_position_m: tuple[float, float, float] = (0.0, -0.5, 0.0),
                 chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES):
        if not sample_period_s >= 0.0:
            raise ValueError(f"sample period must be >= 0 s, got {sample_period_s}")
        self.path = Path(path)
        self.sample_period_s = sample_period_s
        self.colour_scale = colour_scale
        self.samples_written = 0
        self._colour_bar_position_m = colour_bar_position_m
        self._chunk_size_bytes = chunk_size_bytes
        self._stream = None
        self._writer: Writer | None = None
        self._last_time_ns = 0
        self._outcome_logged = False

    # --- observer hooks ------------------------------------------------------------------------

    def on_start(self, info: TrialInfo, scene: SceneView) -> None:
        """Open the file, write schemas, channels and metadata, and note the scene's layout."""
        if self.colour_scale is None:
            self.colour_scale = full_pressure_torque_scale(scene.solver)
        self._scene = scene
        self._prepare_layout(scene)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self.path, "wb")
        self._writer = Writer(self._stream, chunk_size=self._chunk_size_bytes,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"softsim {softsim.__version__}")
        self._channels = {
            "/tf": self._protobuf_channel("/tf", fm.FrameTransforms),
            "/scene": self._protobuf_channel("/scene", fm.SceneUpdate),
            "/joint_states": self._protobuf_channel("/joint_states", fm.JointStates),
            "/pressure": self._json_channel("/pressure", PRESSURE_SCHEMA),
            "/events": self._protobuf_channel("/events", fm.Log),
        }
        self._writer.add_metadata("softsim", {
            "version": softsim.__version__,
            "trial": str(info.trial),
            "object": info.object_name,
            "seed": str(info.seed),
            "scenario_name": info.scenario_name,
            "robot": scene.compiled.name,
            "robot_link_count": str(len(scene.link_names)),
            "sample_period_s": repr(self.sample_period_s),
            "time": "log time is simulated time in ns from the trial's start",
        })
        table = scene.solver.table
        self._writer.add_metadata("soft_joints", {
            "names": ",".join(table.names),
            "dofs": ",".join(table.dofs),
            "fingers": ",".join(table.fingers[f] for f in table.finger_of),
            "segments": ",".join(str(s) for s in table.segment),
            "effort": "elastic torque -k (q - q_rest(P)), N m (N for stretch), in /joint_states",
        })
        self._writer.add_metadata("scenario", dict(info.metadata))
        self._writer.add_metadata(COLOUR_SCALE_METADATA, self.colour_scale.metadata())
        self._stream.flush()

    def on_sample(self, time_s: float, scene: SceneView) -> None:
        """Write one sample of every channel at simulated time ``time_s``."""
        time_ns = _nanoseconds(time_s)
        stamp = _timestamp(time_ns)
        transforms = []
        for frames in self._bodies:
            position, orientation = bf.world_poses(scene.client, frames)
            relative_position, relative_orientation = bf.parent_relative(frames, position, orientation)
            for row, frame_id in enumerate(frames.frame_ids):
                transforms.append(fm.FrameTransform(
                    timestamp=stamp, parent_frame_id=frames.parent_frame_ids[row], child_frame_id=frame_id,
                    translation=_vector(relative_position[row]), rotation=_quaternion(relative_orientation[row])))
        self._write("/tf", time_ns, fm.FrameTransforms(transforms=transforms).encode())
        elastic_torque = scene.solver.elastic_torque()
        self._write("/scene", time_ns, self._scene_update(stamp, scene, elastic_torque).encode())
        self._write("/joint_states", time_ns, self._joint_states(stamp, scene, elastic_torque).encode())
        channels = scene.solver.channels
        pressure = {"timestamp": {"sec": stamp.sec, "nsec": stamp.nsec},
                    "pressure_pa": dict(zip(channels.names, channels.pressure_pa.tolist())),
                    "command_pa": dict(zip(channels.names, channels.command_pa.tolist()))}
        self._write("/pressure", time_ns, json.dumps(pressure).encode())
        self.samples_written += 1
        self._stream.flush()

    def on_event(self, time_s: float, name: str, detail: str) -> None:
        """Write a task event to ``/events`` (an ``outcome`` event at its outcome's level)."""
        level = fm.LogLevel.Info
        if name == "outcome":
            level = OUTCOME_LEVELS.get(detail.split(":", 1)[0].strip(), fm.LogLevel.Warning)
            self._outcome_logged = True
        self._log(_nanoseconds(time_s), level, f"{name}: {detail}" if detail else name)

    def on_end(self, outcome: str, reason: str, metrics: dict[str, float]) -> None:
        """Write the outcome (event and metadata), the summary, and close the file."""
        if self._writer is None:
            return
        try:
            if not self._outcome_logged:
                self.on_event(self._last_time_ns * 1e-9, "outcome", f"{outcome}: {reason}")
            record = {"outcome": outcome, "reason": reason}
            record.update({name: repr(float(value)) for name, value in metrics.items()})
            self._writer.add_metadata("outcome", record)
            self._writer.finish()
        finally:
            self._stream.close()
            self._writer = None

    # --- layout, built once --------------------------------------------------------------------

    def _prepare_layout(self, scene: SceneView) -> None:
        """Frames, shapes, segments and movable joints of the scene, read once at the start."""
        client = scene.client
        self._bodies = [bf.body_frames(client, scene.robot, scene.link_names)]
        robot_frame_of = dict(zip(self._bodies[0].links, self._bodies[0].frame_ids))
        self._segments = _segments(scene)
        segment_of_link = {link: row for row, link in enumerate(self._segments.links)}
        self._entities = _link_entities(client, scene.robot, robot_frame_of, segment_of_link, "robot/")
        for name, body in {**scene.static_ids, **scene.object_ids}.items():
            link_names = {-1: name}
            for j in range(p.getNumJoints(body, physicsClientId=client)):
                link_names[j] = f"{name}/{p.getJointInfo(body, j, physicsClientId=client)[12].decode()}"
            frames = bf.body_frames(client, body, link_names)
            self._bodies.append(frames)
            self._entities += _link_entities(client, body, dict(zip(frames.links, frames.frame_ids)), {}, "")
        self._fixed_primitives = [None if entity.segment >= 0 else _primitives(entity, None)
                                  for entity in self._entities]
        self._colour_bar = self._colour_bar_primitives()
        movable = movable_joints(client, scene.robot)
        self._movable_joints = movable
        self._joint_names = [p.getJointInfo(scene.robot, j, physicsClientId=client)[1].decode() for j in movable]
        soft_column = {int(j): i for i, j in enumerate(scene.solver.table.joint_index)}
        self._soft_rows = np.array([row for row, j in enumerate(movable) if j in soft_column], dtype=int)
        self._soft_dofs = np.array([soft_column[j] for j in movable if j in soft_column], dtype=int)

    # --- messages ------------------------------------------------------------------------------

    def _scene_update(self, stamp, scene: SceneView, elastic_torque: np.ndarray):
        """Every body's shapes, segments coloured by inner force, contact arrows, the colour bar."""
        segment_rgba = self.colour_scale.rgba(self._segments.inner_force_nm(elastic_torque))
        entities = []
        for entity, fixed in zip(self._entities, self._fixed_primitives):
            primitives = fixed if fixed is not None else _primitives(entity, segment_rgba[entity.segment])
            entities.append(fm.SceneEntity(timestamp=stamp, frame_id=entity.frame_id, id=entity.entity_id,
                                           frame_locked=True, **primitives))
        entities.append(self._contact_entity(stamp, scene))
        entities.append(fm.SceneEntity(timestamp=stamp, frame_id=bf.WORLD_FRAME, id="inner_force_colour_bar",
                                       frame_locked=False, **self._colour_bar))
        return fm.SceneUpdate(entities=entities)

    def _contact_entity(self, stamp, scene: SceneView):
        """Contact points of the whole world as arrows along the normal, scaled by normal force."""
        contacts = [c for c in p.getContactPoints(physicsClientId=scene.client) if c[9] > 0.0]
        arrows = []
        if contacts:
            points = np.array([c[6] for c in contacts])
            normals = np.array([c[7] for c in contacts])
            force_n = np.array([c[9] for c in contacts])
            rotations = bf.quaternions_from_x_to(normals / np.linalg.norm(normals, axis=1, keepdims=True))
            colour = _colour(CONTACT_RGBA)
            for point, rotation, force in zip(points, rotations, force_n):
                length = CONTACT_ARROW_M_PER_N * force
                arrows.append(fm.ArrowPrimitive(
                    pose=fm.Pose(position=_vector(point), orientation=_quaternion(rotation)),
                    shaft_length=0.8 * length, shaft_diameter=0.002, head_length=0.2 * length,
                    head_diameter=0.005, color=colour))
        return fm.SceneEntity(timestamp=stamp, frame_id=bf.WORLD_FRAME, id="contacts", frame_locked=False,
                              arrows=arrows,
                              metadata=[fm.KeyValuePair(key="arrow_m_per_n", value=repr(CONTACT_ARROW_M_PER_N))])

    def _colour_bar_primitives(self) -> dict[str, list]:
        """A vertical bar of the inner-force colour scale with its end values in N m."""
        scale = self.colour_scale
        x, y, z = self._colour_bar_position_m
        values = np.linspace(scale.min_nm, scale.max_nm, COLOUR_BAR_STEPS)
        cubes = [
            fm.CubePrimitive(pose=_pose((x, y, z + (k + 0.5) * COLOUR_BAR_STEP_M), (0, 0, 0, 1)),
                             size=fm.Vector3(x=COLOUR_BAR_STEP_M, y=COLOUR_BAR_STEP_M, z=COLOUR_BAR_STEP_M),
                             color=_colour(rgba))
            for k, rgba in enumerate(scale.rgba(values))
        ]
        top = z + COLOUR_BAR_STEPS * COLOUR_BAR_STEP_M
        labels = [(z, f"{scale.min_nm:.3g} N m"), (top, f"{scale.max_nm:.3g} N m"),
                  (top + 0.03, f"inner force |elastic torque| ({scale.colormap})")]
        texts = [fm.TextPrimitive(pose=_pose((x, y + 0.03, height), (0, 0, 0, 1)), billboard=True, font_size=14.0,
                                  scale_invariant=True, color=_colour((1, 1, 1, 1)), text=text)
                 for height, text in labels]
        return {"cubes": cubes, "texts": texts}

    def _joint_states(self, stamp, scene: SceneView, elastic_torque: np.ndarray):
        """Every movable joint of the robot; soft joints' effort is the elastic torque."""
        states = p.getJointStates(scene.robot, self._movable_joints, physicsClientId=scene.client)
        position = [s[0] for s in states]
        velocity = [s[1] for s in states]
        effort = np.array([s[3] for s in states], dtype=float)
        effort[self._soft_rows] = elastic_torque[self._soft_dofs]
        return fm.JointStates(timestamp=stamp, joints=[
            fm.JointState(name=name, position=q, velocity=v, effort=e)
            for name, q, v, e in zip(self._joint_names, position, velocity, effort.tolist())])

    # --- writing -------------------------------------------------------------------------------

    def _protobuf_channel(self, topic: str, message_type) -> int:
        schema = message_type.get_schema()
        schema_id = self._writer.register_schema(schema.name, schema.encoding, schema.data)
        return self._writer.register_channel(topic, "protobuf", schema_id)

    def _json_channel(self, topic: str, schema: dict) -> int:
        schema_id = self._writer.register_schema(schema["title"], "jsonschema", json.dumps(schema).encode())
        return self._writer.register_channel(topic, "json", schema_id)

    def _write(self, topic: str, time_ns: int, data: bytes) -> None:
        self._last_time_ns = max(self._last_time_ns, time_ns)
        self._writer.add_message(self._channels[topic], log_time=time_ns, data=data, publish_time=time_ns)

    def _log(self, time_ns: int, level, message: str) -> None:
        self._write("/events", time_ns, fm.Log(timestamp=_timestamp(time_ns), level=level, message=message,
                                               name="softsim.trial").encode())


def _segments(scene: SceneView) -> _Segments:
    """Group the soft DOFs by (finger, segment); a segment's body is its last DOF's child link."""
    table = scene.solver.table
    keys = list(dict.fromkeys(zip(table.finger_of.tolist(), table.segment.tolist())))
    last_dof = {}
    for i, key in enumerate(zip(table.finger_of.tolist(), table.segment.tolist())):
        last_dof[key] = i
    rotational = np.flatnonzero(np.isin(np.array(table.dofs), ROTATIONAL_DOFS))
    row_of = {key: row for row, key in enumerate(keys)}
    dof_segment = np.array([row_of[(int(table.finger_of[i]), int(table.segment[i]))] for i in rotational], dtype=int)
    links = tuple(int(table.joint_index[last_dof[key]]) for key in keys)
    return _Segments(links, dof_segment, rotational)


def _link_entities(client: int, body: int, frame_of: dict[int, str], segment_of_link: dict[int, int],
                   id_prefix: str) -> list[_LinkEntity]:
    """The visual shapes of ``body`` grouped into one entity per link."""
    entities: dict[int, _LinkEntity] = {}
    for shape in p.getVisualShapeData(body, physicsClientId=client):
        link, geometry, dimensions, filename = shape[1], shape[2], shape[3], shape[4]
        position, orientation, rgba = tuple(shape[5]), tuple(shape[6]), tuple(shape[7])
        if link not in frame_of:
            continue
        entity = entities.setdefault(link, _LinkEntity(id_prefix + frame_of[link], frame_of[link],
                                                       segment=segment_of_link.get(link, -1)))
        if geometry == p.GEOM_BOX:
            entity.shapes.append(_Shape("cube", position, orientation, tuple(dimensions), rgba))
        elif geometry == p.GEOM_SPHERE:
            diameter = 2.0 * dimensions[0]
            entity.shapes.append(_Shape("sphere", position, orientation, (diameter,) * 3, rgba))
        elif geometry in (p.GEOM_CYLINDER, p.GEOM_CAPSULE):
            diameter = 2.0 * dimensions[1]
            entity.shapes.append(_Shape("cylinder", position, orientation, (diameter, diameter, dimensions[0]), rgba))
        elif geometry == p.GEOM_MESH:
            url = Path(filename.decode()).resolve().as_uri() if filename else ""
            entity.shapes.append(_Shape("model", position, orientation, tuple(dimensions), rgba, url))
        elif geometry == p.GEOM_PLANE:
            entity.shapes.append(_Shape("cube", position, orientation, (PLANE_SIZE_M, PLANE_SIZE_M, 0.001), rgba))
    return list(entities.values())


def _primitives(entity: _LinkEntity, override_rgba) -> dict[str, list]:
    """The primitives of one link's shapes, by SceneEntity field; ``override_rgba`` recolours them all."""
    primitives: dict[str, list] = {"cubes": [], "spheres": [], "cylinders": [], "models": []}
    for shape in entity.shapes:
        colour = _colour(shape.rgba if override_rgba is None else override_rgba)
        pose = _pose(shape.position_m, shape.orientation_xyzw)
        size = fm.Vector3(x=shape.size_m[0], y=shape.size_m[1], z=shape.size_m[2])
        if shape.kind == "cube":
            primitives["cubes"].append(fm.CubePrimitive(pose=pose, size=size, color=colour))
        elif shape.kind == "sphere":
            primitives["spheres"].append(fm.SpherePrimitive(pose=pose, size=size, color=colour))
        elif shape.kind == "cylinder":
            primitives["cylinders"].append(fm.CylinderPrimitive(pose=pose, size=size, bottom_scale=1.0,
                                                                top_scale=1.0, color=colour))
        else:
            primitives["models"].append(fm.ModelPrimitive(pose=pose, scale=size, color=colour,
                                                          override_color=True, url=shape.url))
    return primitives


def _nanoseconds(time_s: float) -> int:
    return int(round(time_s * 1e9))


def _timestamp(time_ns: int):
    return fm.Timestamp(sec=time_ns // 1_000_000_000, nsec=time_ns % 1_000_000_000)


def _vector(v) -> fm.Vector3:
    return fm.Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quaternion(q) -> fm.Quaternion:
    return fm.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _pose(position, orientation) -> fm.Pose:
    return fm.Pose(position=_vector(position), orientation=_quaternion(orientation))


def _colour(rgba) -> fm.Color:
    return fm.Color(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))
