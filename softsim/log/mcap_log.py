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

Metadata records: ``softsim`` (version, the pybullet, numpy and Python versions, the inputs
fingerprint of the batch when it made the logger, trial, object, seed, scenario name, robot,
sample period), ``soft_joints`` (names, DOFs, fingers and segments, comma-separated),
``scenario`` (the trial's ``TrialInfo.metadata``: object, integrator and the resolved scenario
as YAML), ``inner_force_colour_scale`` (see :mod:`softsim.log.colour_scale`) and, at the end,
``outcome`` (outcome, reason and the trial's metrics).

Samples: the start state at ``on_start`` (t = 0 in a trial), one at each ``on_sample`` (every
sample period), and the end state at ``on_end`` (the trial's last state, also the state a
diverged trial stopped in) unless the last periodic sample was already of it; the first and
last samples are off the period grid.

Everything in a sample that does not change (frame and joint names, shapes, the colour bar) is
encoded once per trial with foxglove-sdk; each sample only writes its timestamp, poses, joint
values, colours and contacts into it (:mod:`softsim.log.protobuf_wire`). The messages decode as
if built from foxglove-sdk objects, at a fraction of the cost (docs/logging.md, "What logging costs").

Log time is simulated time (ns from the trial's start). The file is written in zstd chunks of
``chunk_size_bytes`` and flushed after every sample, so if the process dies between samples
everything up to the last closed chunk is on disk and readable (``read_trial_log`` reads such
a file); ``on_end``, which the trial loop calls also on divergence and Ctrl-C, writes the end
state, the summary and closes the file. Every chunk, the data section and the summary carry a
CRC, so ``read_trial_log`` tells a damaged file from a whole one.
"""

from __future__ import annotations

import functools
import json
import platform
from dataclasses import dataclass, field
from importlib import metadata as package_metadata
from pathlib import Path

import foxglove.messages as fm
import numpy as np
import pybullet as p
from mcap.writer import CompressionType, Writer

import softsim
from softsim.log import body_frames as bf
from softsim.log import protobuf_wire as wire
from softsim.log.colour_scale import METADATA_NAME as COLOUR_SCALE_METADATA
from softsim.log.colour_scale import ROTATIONAL_DOFS, ColourScale, full_pressure_torque_scale
from softsim.physics.soft_joints import movable_joints
from softsim.task.observer import SceneView, TrialInfo, sample_steps

DEFAULT_SAMPLE_PERIOD_S = 1.0 / 30.0
DEFAULT_CHUNK_SIZE_BYTES = 128 * 1024
CONTACT_ARROW_M_PER_N = 0.01
CONTACT_RGBA = (0.9, 0.1, 0.1, 1.0)
PLANE_SIZE_M = 10.0
COLOUR_BAR_STEPS = 10
COLOUR_BAR_STEP_M = 0.02
# per shape kind: the SceneEntity field holding its primitives (name, number) and the primitive's colour field;
# foxglove-sdk writes the fields in this order
_PRIMITIVE_FIELDS = {"cube": ("cubes", 8, 3), "sphere": ("spheres", 9, 3), "cylinder": ("cylinders", 10, 5),
                     "model": ("models", 14, 3)}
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
    of the trial's solver; ``colour_bar_position_m`` is where the bar stands in the world;
    ``inputs_sha256`` is the fingerprint of the inputs behind the trial (the digest on the
    first line of a results folder's scenario.yaml, :mod:`softsim.task.fingerprint`), written
    into the ``softsim`` record when given (:func:`scenario_loggers` gives it).

    Besides a sample at each ``on_sample``, the logger writes the start state in ``on_start``
    and the end state in ``on_end``: the trial loop calls ``on_end`` before it closes the
    pybullet client, so the state there is the trial's last one (after a divergence, the
    state it diverged in, at the solver's time).
    """

    def __init__(self, path: str | Path, sample_period_s: float = DEFAULT_SAMPLE_PERIOD_S,
                 colour_scale: ColourScale | None = None,
                 colour_bar_position_m: tuple[float, float, float] = (0.0, -0.5, 0.0),
                 chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES, inputs_sha256: str | None = None):
        if not sample_period_s >= 0.0:
            raise ValueError(f"sample period must be >= 0 s, got {sample_period_s}")
        self.path = Path(path)
        self.sample_period_s = sample_period_s
        self.colour_scale = colour_scale
        self.inputs_sha256 = inputs_sha256
        self.samples_written = 0
        self._colour_bar_position_m = colour_bar_position_m
        self._chunk_size_bytes = chunk_size_bytes
        self._stream = None
        self._writer: Writer | None = None
        self._last_time_ns = 0
        self._last_sample_ns: int | None = None
        self._outcome_logged = False

    # --- observer hooks ------------------------------------------------------------------------

    def on_start(self, info: TrialInfo, scene: SceneView) -> None:
        """Open the file, write schemas, channels and metadata, note the scene's layout, and
        write the start state as the first sample."""
        if self.colour_scale is None:
            self.colour_scale = full_pressure_torque_scale(scene.solver)
        self._scene = scene
        self._prepare_layout(scene)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self.path, "wb")
        try:
            self._start_file(info, scene)
            self._sample(scene.solver.time_s, scene)
        except BaseException:  # the trial calls on_end only for observers whose on_start returned
            self._stream.close()
            self._writer = None
            raise

    def _start_file(self, info: TrialInfo, scene: SceneView) -> None:
        """Header, schemas, channels and the metadata records known at the start."""
        self._writer = Writer(self._stream, chunk_size=self._chunk_size_bytes,
                              compression=CompressionType.ZSTD, enable_data_crcs=True)
        self._writer.start(profile="", library=f"softsim {softsim.__version__}")
        self._channels = {
            "/tf": self._protobuf_channel("/tf", fm.FrameTransforms),
            "/scene": self._protobuf_channel("/scene", fm.SceneUpdate),
            "/joint_states": self._protobuf_channel("/joint_states", fm.JointStates),
            "/pressure": self._json_channel("/pressure", PRESSURE_SCHEMA),
            "/events": self._protobuf_channel("/events", fm.Log),
        }
        dt_s = scene.solver.settings.dt_s
        versions = {"version": softsim.__version__, "pybullet_version": package_metadata.version("pybullet"),
                    "numpy_version": np.__version__, "python_version": platform.python_version()}
        if self.inputs_sha256:
            versions["inputs_sha256"] = self.inputs_sha256
        self._writer.add_metadata("softsim", {
            **versions,
            "trial": str(info.trial),
            "object": info.object_name,
            "seed": str(info.seed),
            "scenario_name": info.scenario_name,
            "robot": scene.compiled.name,
            "robot_link_count": str(len(scene.link_names)),
            "sample_period_s": repr(sample_steps(self.sample_period_s, dt_s) * dt_s),
            "time": "log time is simulated time in ns from the trial's start",
            "samples": "the start state (t = 0), one every sample_period_s, and the end state (the trial's last, "
                       "also after a divergence) unless a periodic sample was of it: the first and last samples "
                       "are off the period grid",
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
        self._sample(time_s, scene)

    def _sample(self, time_s: float, scene: SceneView) -> None:
        """One sample of every channel at ``time_s`` (a time is sampled once: noted first, so
        a sample cut short by Ctrl-C is not written again by ``on_end``)."""
        time_ns = _nanoseconds(time_s)
        self._last_sample_ns = time_ns
        # the timestamp is field 1 of FrameTransform, SceneEntity and JointStates alike
        stamp = fm.FrameTransform(timestamp=_timestamp(time_ns)).encode()
        self._write("/tf", time_ns, self._frame_transforms(stamp, scene))
        elastic_torque = scene.solver.elastic_torque()
        self._write("/scene", time_ns, self._scene_update(stamp, scene, elastic_torque))
        self._write("/joint_states", time_ns, self._joint_states(stamp, scene, elastic_torque))
        self._write("/pressure", time_ns, _pressure(time_ns, scene))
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
        """Write the end state, the outcome (event and metadata), the summary, and close the file."""
        if self._writer is None:
            return
        try:
            try:
                self._end_sample()
            finally:  # the file is finished even if the end sample failed
                if not self._outcome_logged:
                    self.on_event(self._last_time_ns * 1e-9, "outcome", f"{outcome}: {reason}")
                record = {"outcome": outcome, "reason": reason}
                record.update({name: repr(float(value)) for name, value in metrics.items()})
                self._writer.add_metadata("outcome", record)
                self._writer.finish()
        finally:
            self._stream.close()
            self._writer = None

    def _end_sample(self) -> None:
        """The state the trial ended in, at the solver's time, unless the last sample was of it.

        The trial loop calls ``on_end`` from its ``finally`` before it closes the pybullet
        client, so the scene is there to read (after a divergence it holds the state that
        diverged, possibly NaN; after an interrupt, the state where the loop stopped). Should
        the client be gone, an ``/events`` warning says why there is no end sample.
        """
        scene = self._scene
        time_s = scene.solver.time_s
        if _nanoseconds(time_s) == self._last_sample_ns:
            return
        try:
            self._sample(time_s, scene)
        except p.error as error:
            self._log(max(self._last_time_ns, _nanoseconds(time_s)), fm.LogLevel.Warning,
                      f"end state not logged: pybullet: {error}")

    # --- layout, built once --------------------------------------------------------------------

    def _prepare_layout(self, scene: SceneView) -> None:
        """Frames, shapes, segments and movable joints of the scene, read once at the start."""
        client = scene.client
        bodies = [bf.body_frames(client, scene.robot, scene.link_names)]
        robot_frame_of = dict(zip(bodies[0].links, bodies[0].frame_ids))
        self._segments = _segments(scene)
        segment_of_link = {link: row for row, link in enumerate(self._segments.links)}
        self._entities = _link_entities(client, scene.robot, robot_frame_of, segment_of_link, "robot/")
        for name, body in scene.world_bodies().items():
            link_names = {-1: name}
            for j in range(p.getNumJoints(body, physicsClientId=client)):
                link_names[j] = f"{name}/{p.getJointInfo(body, j, physicsClientId=client)[12].decode()}"
            frames = bf.body_frames(client, body, link_names)
            bodies.append(frames)
            self._entities += _link_entities(client, body, dict(zip(frames.links, frames.frame_ids)), {}, "")
        self._frames = bf.frame_tree(bodies)
        movable = movable_joints(client, scene.robot)
        self._movable_joints = movable
        soft_column = {int(j): i for i, j in enumerate(scene.solver.table.joint_index)}
        self._soft_rows = np.array([row for row, j in enumerate(movable) if j in soft_column], dtype=int)
        self._soft_dofs = np.array([soft_column[j] for j in movable if j in soft_column], dtype=int)
        self._encode_unchanging_parts([p.getJointInfo(scene.robot, j, physicsClientId=client)[1].decode()
                                       for j in movable])

    def _encode_unchanging_parts(self, joint_names: list[str]) -> None:
        """Encode once what every sample repeats: frame and joint names, shapes, the colour bar.

        A sample then only fills in its timestamp, poses, joint values, segment colours and
        contacts (see :mod:`softsim.log.protobuf_wire`).
        """
        self._transform_bodies = _transform_bodies(self._frames)
        self._entity_bodies = [_segment_body(entity) if entity.segment >= 0 else [_entity_body(entity)]
                               for entity in self._entities]
        self._shape_segment = np.array([entity.segment for entity in self._entities if entity.segment >= 0
                                        for _ in entity.shapes], dtype=int)
        self._stamped: dict[int, tuple[wire.Template, wire.Template]] = {}  # by timestamp field size
        self._contact_prefix = fm.SceneEntity(
            frame_id=bf.WORLD_FRAME, id="contacts", frame_locked=False,
            metadata=[fm.KeyValuePair(key="arrow_m_per_n", value=repr(CONTACT_ARROW_M_PER_N))]).encode()
        self._arrow_parts = _arrow_parts()
        self._arrows: dict[int, wire.Template] = {}  # by number of arrows
        self._colour_bar = self._colour_bar_body()
        self._joints = _joints_template(joint_names)

    # --- messages ------------------------------------------------------------------------------

    def _stamped_templates(self, stamp: bytes) -> tuple[wire.Template, wire.Template]:
        """Templates of the ``/tf`` message and of the link entities of ``/scene`` for this timestamp's size.

        Each element carries the timestamp and its length prefix counts it; the encoded size
        changes with the time (a handful of sizes in a trial), so each size gets its templates.
        """
        templates = self._stamped.get(len(stamp))
        if templates is None:
            slot = wire.Stamp(len(stamp))
            transforms = [part for body in self._transform_bodies for part in wire.submessage(1, [slot, *body])]
            entities = [part for body in self._entity_bodies for part in wire.submessage(2, [slot, *body])]
            templates = self._stamped[len(stamp)] = (wire.Template(transforms), wire.Template(entities))
        return templates

    def _frame_transforms(self, stamp: bytes, scene: SceneView) -> bytes:
        """``FrameTransforms``: every frame's pose in its parent frame."""
        position, orientation = bf.relative_poses(scene.client, self._frames)
        values = wire.positive_zero(np.hstack([position, orientation]))
        return self._stamped_templates(stamp)[0].fill(values, stamp)

    def _scene_update(self, stamp: bytes, scene: SceneView, elastic_torque: np.ndarray) -> bytes:
        """``SceneUpdate``: every body's shapes, segments coloured by inner force, contact arrows, the colour bar."""
        segment_rgba = self.colour_scale.rgba(self._segments.inner_force_nm(elastic_torque))
        entities = self._stamped_templates(stamp)[1].fill(segment_rgba[self._shape_segment], stamp)
        return entities + wire.stamped_records(2, stamp, [self._contact_body(scene), self._colour_bar])

    def _contact_body(self, scene: SceneView) -> bytes:
        """The ``contacts`` entity: every contact point as an arrow along the normal, scaled by normal force."""
        contacts = [c for c in p.getContactPoints(physicsClientId=scene.client) if c[9] > 0.0]
        if not contacts:
            return self._contact_prefix
        rows = np.array([c[6] + c[7] + (c[9],) for c in contacts])  # point on B, normal, normal force
        normals = rows[:, 3:6]
        rotations = bf.quaternions_from_x_to(normals / np.linalg.norm(normals, axis=1, keepdims=True))
        length = CONTACT_ARROW_M_PER_N * rows[:, 6:]
        arrows = self._arrows.get(len(contacts))
        if arrows is None:
            arrows = self._arrows[len(contacts)] = wire.Template(self._arrow_parts * len(contacts))
        values = np.hstack([rows[:, :3], rotations, 0.8 * length, 0.2 * length])
        return self._contact_prefix + arrows.fill(wire.positive_zero(values))

    def _colour_bar_body(self) -> bytes:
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
        return fm.SceneEntity(frame_id=bf.WORLD_FRAME, id="inner_force_colour_bar", frame_locked=False,
                              cubes=cubes, texts=texts).encode()

    def _joint_states(self, stamp: bytes, scene: SceneView, elastic_torque: np.ndarray) -> bytes:
        """``JointStates``: every movable joint of the robot; soft joints' effort is the elastic torque."""
        states = p.getJointStates(scene.robot, self._movable_joints, physicsClientId=scene.client)
        values = np.array([(s[0], s[1], s[3]) for s in states], dtype=float)
        values[self._soft_rows, 2] = elastic_torque[self._soft_dofs]
        return stamp + self._joints.fill(values)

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


def _transform_bodies(frames: bf.FrameTree) -> list[list[wire.Part]]:
    """A ``FrameTransform`` per frame without its timestamp: frame ids, then translation and rotation slots."""
    return [[fm.FrameTransform(parent_frame_id=parent, child_frame_id=child).encode(),
             *wire.submessage(4, wire.doubles((1, 2, 3))), *wire.submessage(5, wire.doubles((1, 2, 3, 4)))]
            for parent, child in zip(frames.parent_frame_ids, frames.frame_ids)]


def _joints_template(names: list[str]) -> wire.Template:
    """``JointStates.joints`` (field 2): name, then position, velocity and effort slots (acceleration unset)."""
    joints = [wire.submessage(2, [fm.JointState(name=name).encode(), *wire.doubles((2, 3, 5))]) for name in names]
    return wire.Template([part for joint in joints for part in joint])


def _arrow_parts() -> list[wire.Part]:
    """``SceneEntity.arrows`` (field 7): pose and shaft and head lengths in slots, diameters and colour fixed."""
    pose = [*wire.submessage(1, wire.doubles((1, 2, 3))), *wire.submessage(2, wire.doubles((1, 2, 3, 4)))]
    return wire.submessage(7, [
        *wire.submessage(1, pose), *wire.doubles((2,)), fm.ArrowPrimitive(shaft_diameter=0.002).encode(),
        *wire.doubles((4,)), fm.ArrowPrimitive(head_diameter=0.005, color=_colour(CONTACT_RGBA)).encode()])


def _entity_body(entity: _LinkEntity) -> bytes:
    """A link's ``SceneEntity`` without its timestamp, its shapes in their own colours."""
    return fm.SceneEntity(frame_id=entity.frame_id, id=entity.entity_id, frame_locked=True,
                          **_primitives(entity)).encode()


def _segment_body(entity: _LinkEntity) -> list[wire.Part]:
    """A segment's ``SceneEntity`` without its timestamp, the colour of every shape in slots."""
    parts = [fm.SceneEntity(frame_id=entity.frame_id, id=entity.entity_id, frame_locked=True).encode()]
    for shape in sorted(entity.shapes, key=lambda s: _PRIMITIVE_FIELDS[s.kind][1]):
        _, entity_field, colour_field = _PRIMITIVE_FIELDS[shape.kind]
        colour = wire.submessage(colour_field, wire.doubles((1, 2, 3, 4)))
        if shape.kind == "model":  # its override_color and url fields come after the colour
            before = fm.ModelPrimitive(pose=_pose(shape.position_m, shape.orientation_xyzw),
                                       scale=_vector(shape.size_m)).encode()
            after = fm.ModelPrimitive(override_color=True, url=shape.url).encode()
            parts += wire.submessage(entity_field, [before, *colour, after])
        else:
            parts += wire.submessage(entity_field, [_primitive(shape, None).encode(), *colour])
    return parts


def _pressure(time_ns: int, scene: SceneView) -> bytes:
    """The ``/pressure`` JSON message."""
    channels = scene.solver.channels
    sec, nsec = divmod(time_ns, 1_000_000_000)
    return json.dumps({"timestamp": {"sec": sec, "nsec": nsec},
                       "pressure_pa": dict(zip(channels.names, channels.pressure_pa.tolist())),
                       "command_pa": dict(zip(channels.names, channels.command_pa.tolist()))}).encode()


def _primitives(entity: _LinkEntity) -> dict[str, list]:
    """The primitives of one link's shapes in their own colours, by SceneEntity field."""
    primitives: dict[str, list] = {name: [] for name, _, _ in _PRIMITIVE_FIELDS.values()}
    for shape in entity.shapes:
        primitives[_PRIMITIVE_FIELDS[shape.kind][0]].append(_primitive(shape, _colour(shape.rgba)))
    return primitives


def _primitive(shape: _Shape, colour):
    """A shape's primitive; ``colour`` None leaves the colour out."""
    pose = _pose(shape.position_m, shape.orientation_xyzw)
    size = _vector(shape.size_m)
    if shape.kind == "cube":
        return fm.CubePrimitive(pose=pose, size=size, color=colour)
    if shape.kind == "sphere":
        return fm.SpherePrimitive(pose=pose, size=size, color=colour)
    if shape.kind == "cylinder":
        return fm.CylinderPrimitive(pose=pose, size=size, bottom_scale=1.0, top_scale=1.0, color=colour)
    return fm.ModelPrimitive(pose=pose, scale=size, color=colour, override_color=True, url=shape.url)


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


def scenario_loggers(scenario, logs_dir: Path):
    """The observer factory that logs the trials ``scenario.logging`` asks for into ``logs_dir``
    (``<trial>.mcap``), or None when it asks for none: what a batch uses unless told otherwise.

    Its loggers write the scenario's inputs fingerprint (the digest on the first line of the
    batch's scenario.yaml, computed here once for the batch) into each log."""
    logging = scenario.logging
    if logging.mcap_trials == 0:
        return None
    first = None if logging.mcap_trials == "all" else logging.mcap_trials
    return functools.partial(_trial_loggers, Path(logs_dir), 1.0 / logging.sample_rate_hz, first,
                             inputs_sha256(scenario))


def inputs_sha256(scenario) -> str:
    """The scenario's inputs fingerprint, as a results folder's scenario.yaml states it on its
    first line (``# inputs sha256 <digest>: ...``, :func:`softsim.task.fingerprint.fingerprint_line`)."""
    from softsim.task.fingerprint import PREFIX, fingerprint_line

    line = fingerprint_line([scenario])
    digest = line.removeprefix(PREFIX).partition(":")[0]
    if not line.startswith(PREFIX) or len(digest) != 64:
        raise ValueError(f"unexpected inputs fingerprint line {line!r}")
    return digest


def _trial_loggers(logs_dir: Path, sample_period_s: float, first_trials: int | None, inputs_digest: str | None,
                   info: TrialInfo) -> list:
    """An MCAP logger for a trial the scenario asks to log (top level: workers pickle it)."""
    if first_trials is not None and info.trial >= first_trials:
        return []
    logs_dir.mkdir(parents=True, exist_ok=True)
    return [McapTrialLogger(logs_dir / f"{info.trial}.mcap", sample_period_s, inputs_sha256=inputs_digest)]
