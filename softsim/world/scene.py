"""One trial's world: floor, conveyor, box, the compiled robot and the object, in a fresh client.

Each trial gets its own pybullet DIRECT client, built from nothing in a fixed order, so a trial
is a pure function of the resolved scenario and its seed whichever process runs it. What is
simulated is only what the scene needs:

- The arm's links (``link_base``..``link6``) are loaded without their collision shapes: in the
  shipped layouts they pass at least 10 cm above the belt and the box rim, so they can touch
  nothing; the palm and the fingers collide. The robot is loaded without self-collision, so
  fingers do not collide with each other.
- Fixed links are merged into their parents, exactly (``softsim.description.fixed_frames``, not
  pybullet's ``URDF_MERGE_FIXED_LINKS``, which misplaces the parent's mass): the palm rides in
  ``link6``, the finger roots too and each tip in its last segment, which makes pybullet's step
  about a quarter cheaper (docs/speed.md). Their frames are kept as fixed poses in their
  carrier links.
- The belt is a kinematic plate (``softsim.world.conveyor``): no pybullet call per step.
- The object is never put to sleep: it rides the belt (docs/world.md, "Sleeping").

Friction: pybullet multiplies the two bodies' coefficients. Object values are meant against a
rubber-like surface (coefficient 1.0), so the fingers and palm get ``robot.finger_friction``
(default 1.0, silicone rubber; Elastosil/Ecoflex-class silicone against smooth plastics is
commonly quoted at 0.8-1.5) and the effective finger-object coefficient is the object's own
(0.65 for PLA, 0.55 for ABS). Their sticking contacts are anchored (``robot.friction_anchor``,
``softsim.world.contact``), so a held object does not creep in the grasp.
"""

from __future__ import annotations

import functools
import hashlib
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

import xml.etree.ElementTree as ET

from softsim.atomic_file import write_atomically
from softsim.description import urdf_elements as ue
from softsim.description.compiler import CompiledModel, compile_description, compile_file, is_yaml_description
from softsim.description.fixed_frames import (CarriedFrame, carried_frames, compose_poses, inverse_pose,
                                              link_limit_problem, merge_fixed_links)
from softsim.description.model import (CylinderPalm, FileCalibration, FingerLayout, UrdfArm, check_description,
                                       load_description)
from softsim.source import file_stamps
from softsim.errors import SoftsimError
from softsim.physics.engine import connect as new_client
from softsim.quiet_output import STDOUT_FD, silenced
from softsim.physics.soft_joints import build_table, joint_indices_by_name, link_indices_by_name
from softsim.physics.solver import SoftJointSolver, SolverSettings
from softsim.task.observer import SceneView
from softsim.world.box import Box, BoxSpec
from softsim.world.contact import PadContact
from softsim.world.conveyor import Conveyor, ConveyorSpec
from softsim.world.objects import ObjectSpec, spawn

ARM_LINKS_WITHOUT_COLLISION = ("link_base", "link1", "link2", "link3", "link4", "link5", "link6")
PALM_LINK = "palm"


COMPILED_KEPT = 8
"""How many compiled robots a process remembers (the most recently compiled)."""
_COMPILED: dict = {}
"""Per robot config: the compiled model, the files its compile read (description, calibration
files, arm URDF) and their stamps then."""


def compile_robot(robot) -> CompiledModel:
    """Compile the scenario's description with its overrides (pure; cached per process while the
    files it read keep their size and modification time, so a description or calibration file
    edited in a notebook is compiled again, not served stale).

    The description is any file ``softsim compile`` takes; the overrides edit a YAML description
    only (a ``.urdf.xacro`` or ``.urdf`` is compiled as it is, so setting one is an error).
    """
    remembered = _COMPILED.get(robot)
    if remembered is not None and file_stamps(remembered[1]) == remembered[2]:
        return remembered[0]
    model, files = _compile_robot(robot)
    _COMPILED.pop(robot, None)
    _COMPILED[robot] = (model, files, file_stamps(files))
    if len(_COMPILED) > COMPILED_KEPT:  # a sweep compiles a robot per point: keep the latest few
        del _COMPILED[next(iter(_COMPILED))]
    return model


def _compile_robot(robot) -> tuple[CompiledModel, tuple[Path, ...]]:
    """The compiled robot and the files its compile read."""
    overrides = robot.overrides
    if not is_yaml_description(robot.description):
        given = [name for name, value in overrides if value is not None]
        if given:
            raise SoftsimError(f"{Path(robot.description).name} is compiled as written: overrides apply to a "
                               "YAML description only", field_path=f"robot.overrides.{given[0]}")
        return compile_file(robot.description), (Path(robot.description),)
    loaded = load_description(robot.description)
    description = loaded.description
    gripper = description.gripper
    fingers = gripper.fingers
    template_update = {k: v for k, v in (("segments", overrides.segments), ("dofs", overrides.dofs),
                                         ("joint_placement", overrides.joint_placement)) if v is not None}
    if isinstance(fingers, FingerLayout):
        update = {"template": fingers.template.model_copy(update=template_update)}
        if overrides.finger_radius_m is not None:
            update["radius_m"] = overrides.finger_radius_m
        fingers = fingers.model_copy(update=update)
    else:
        radius = {} if overrides.finger_radius_m is None else {"radius_m": overrides.finger_radius_m}
        fingers = tuple(f.model_copy(update={**template_update, **radius}) for f in fingers)
    palm = gripper.palm
    if overrides.palm_radius_m is not None:
        if not isinstance(palm, CylinderPalm):
            raise SoftsimError(f"{Path(robot.description).name} has a box palm: palm_radius_m sets a cylinder "
                               "palm's radius", field_path="robot.overrides.palm_radius_m")
        palm = palm.model_copy(update={"radius_m": overrides.palm_radius_m})
    description = description.model_copy(
        update={"gripper": gripper.model_copy(update={"fingers": fingers, "palm": palm})})
    return compile_description(check_description(description, loaded.document)), _files_read(loaded)


def _files_read(loaded) -> tuple[Path, ...]:
    """The files compiling a YAML description reads: itself, its calibration files, its arm URDF."""
    files = [loaded.document.path]
    files += [loaded.resolve_path(channel.calibration.file) for channel in loaded.description.actuation.channels
              if isinstance(channel.calibration, FileCalibration)]
    if isinstance(loaded.description.arm, UrdfArm):
        files.append(loaded.resolve_path(loaded.description.arm.path))
    return tuple(files)


@functools.lru_cache(maxsize=8)
def scene_urdf_text(compiled: CompiledModel, visuals: bool = True) -> str:
    """The compiled URDF with its fixed links merged (:func:`merge_fixed_links`) and without the
    collision shapes of the arm links that can touch nothing; without ``visuals``, without any
    visual shape either, for when nothing renders or logs the
    robot (the arm's visual meshes are most of its load, 35 ms of 40; pybullet then reports the
    collision shapes as the visuals). Cached per process: every trial of a batch loads the same
    text, and editing the XML took 14 ms of a trial's set-up."""
    robot = ET.fromstring(compiled.urdf_text)
    for link in robot.iter("link"):
        if link.get("name") in ARM_LINKS_WITHOUT_COLLISION:
            for collision in link.findall("collision"):
                link.remove(collision)
        if not visuals:
            for visual in link.findall("visual"):
                link.remove(visual)
    return merge_fixed_links(ET.tostring(robot, encoding="unicode"))


def arm_urdf_text(compiled: CompiledModel) -> str:
    """The compiled URDF without the fingers (every link below the palm) and without any shapes,
    its fixed links merged: the planner's kinematic model, on which IK works on the arm's joints
    alone (the fingers are not in the palm's chain, and visual meshes would cost most of the load)."""
    robot = ET.fromstring(compiled.urdf_text)
    joints = robot.findall("joint")
    below = set(ue.joint_chains(PALM_LINK, joints)) - {PALM_LINK}
    for joint in joints:
        if joint.find("child").get("link") in below:
            robot.remove(joint)
    for link in robot.findall("link"):
        if link.get("name") in below:
            robot.remove(link)
        else:
            for shape in link.findall("collision") + link.findall("visual"):
                link.remove(shape)
    return merge_fixed_links(ET.tostring(robot, encoding="unicode"))


def _load_urdf(client: int, urdf_text: str, base_xyz_m) -> int:
    """Load a robot URDF text (fixed base, its fixed links already merged) from a temp file named
    by its content hash."""
    digest = hashlib.sha256(urdf_text.encode()).hexdigest()[:16]
    path = Path(tempfile.gettempdir()) / f"softsim-robot-{digest}.urdf"
    if not path.is_file():
        write_atomically(path, urdf_text.encode())
    with silenced(STDOUT_FD):
        return p.loadURDF(str(path), list(base_xyz_m), useFixedBase=True,
                          flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)


def load_arm_body(client: int, compiled: CompiledModel, base_xyz_m) -> int:
    """Load the arm-only kinematic model (``arm_urdf_text``) into ``client``, based as the robot."""
    return _load_urdf(client, arm_urdf_text(compiled), base_xyz_m)


def load_robot_body(client: int, compiled: CompiledModel, base_xyz_m=(0.0, 0.0, 0.0), visuals: bool = True) -> int:
    """Load the scene's URDF of the robot (fixed base, fixed links merged) into ``client``.

    SoftsimError if the merged robot has more links than pybullet can report the state of.
    """
    body = _load_urdf(client, scene_urdf_text(compiled, visuals), base_xyz_m)
    problem = link_limit_problem(p.getNumJoints(body, physicsClientId=client), compiled.soft_joint_count)
    if problem:
        raise SoftsimError(problem, field_path="robot.overrides.segments")
    return body


def finger_link_names(urdf_text: str, fingers) -> set[str]:
    """The links of the fingers named: every link below each finger's root link ``F_root``, by
    the URDF's joints (a finger's name may contain ``_`` or be a prefix of a link name)."""
    joints = ET.fromstring(urdf_text).findall("joint")
    return set().union(*(ue.joint_chains(f"{finger}_root", joints) for finger in fingers))


def connect(dt_s: float, gravity_m_s2: float, solver_iterations: int = 50) -> int:
    """A fresh DIRECT client with the step, gravity, solver iterations and deterministic contact
    ordering set."""
    client = new_client()
    p.setTimeStep(dt_s, physicsClientId=client)
    p.setGravity(0.0, 0.0, -gravity_m_s2, physicsClientId=client)
    p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, numSolverIterations=solver_iterations,
                                physicsClientId=client)
    return client


@dataclass
class RobotBody:
    """The loaded robot: ids and the index maps the planner and the trial loop use."""

    client: int
    body: int
    compiled: CompiledModel
    links: dict[str, int]
    arm_joints: list[int]
    palm_link: int
    """The link carrying the palm (the arm's flange link, with the palm merged into it)."""
    finger_links: frozenset[int]
    effort_limits_n_m: list[float]
    speed_limits_rad_s: np.ndarray
    lower_limits_rad: np.ndarray
    upper_limits_rad: np.ndarray
    tcp_in_palm_m: tuple[float, float, float]
    """The centre of the straight fingers' tips (the TCP) in the palm frame (m): the fingers point
    along the palm's -z, so its z is minus the tip depth."""
    palm_in_link: CarriedFrame
    """The palm frame as a fixed pose in link ``palm_link`` (the palm is merged into it)."""

    @property
    def tip_depth_m(self) -> float:
        """Distance from the palm frame down its -z axis to the straight fingertips' centre."""
        return -self.tcp_in_palm_m[2]

    def palm_pose(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The palm frame's world position (m) and orientation (xyzw) at the current joint state."""
        return frame_pose(self.client, self.body, self.palm_link, self.palm_in_link)


def frame_pose(client: int, body: int, link: int, frame: CarriedFrame):
    """World pose of ``frame``, a fixed pose in link ``link`` of ``body`` (forward kinematics run)."""
    state = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)
    return compose_poses((state[4], state[5]), (frame.xyz_m, frame.quat_xyzw))


def load_robot(client: int, compiled: CompiledModel, base_xyz_m, pads: PadContact,
               visuals: bool = True) -> RobotBody:
    """Load the compiled robot (fixed base, fixed links merged; its visual shapes only with
    ``visuals``), zero the arm's joint damping and give the fingers and palm the ``pads``
    contact. The arm's limits come from the compiled URDF, not from pybullet, which reports a
    continuous joint as bounded by 0 > -1 with no effort."""
    body = load_robot_body(client, compiled, base_xyz_m, visuals)
    links = link_indices_by_name(client, body)
    joints = joint_indices_by_name(client, body)
    arm_joints = [joints[name] for name in compiled.arm_joint_names]
    for j in arm_joints:  # URDF damping breaks position tracking (DESIGN.md section 4)
        p.changeDynamics(body, j, jointDamping=0.0, linearDamping=0.0, angularDamping=0.0,
                         physicsClientId=client)
    frames = carried_frames(compiled.urdf_text)
    palm_frame = frames[PALM_LINK]
    palm = links[palm_frame.carrier]
    fingers = {t.finger for t in compiled.soft_joints}
    finger_links = frozenset(links[name] for name in finger_link_names(compiled.urdf_text, fingers) if name in links)
    pads.apply(client, body, finger_links | {palm})
    # in the palm frame, whatever pose the arm's zero puts the palm in
    to_palm = inverse_pose(frame_pose(client, body, palm, palm_frame))
    tips = [frames[f"{f}_tip"] for f in sorted(fingers)]
    tcp = np.mean([compose_poses(to_palm, frame_pose(client, body, links[t.carrier], t))[0] for t in tips], axis=0)
    if not tcp[2] < 0:
        raise SoftsimError(f"the straight fingertips are {tcp[2]:.3f} m along the palm's +z; fingers point along "
                           "its -z (docs/description.md, mount.rpy_rad)", field_path="robot.description")
    return RobotBody(
        client=client, body=body, compiled=compiled, links=links, arm_joints=arm_joints,
        palm_link=palm, finger_links=finger_links,
        effort_limits_n_m=[limit.effort for limit in compiled.arm_joint_limits],
        speed_limits_rad_s=np.array([limit.velocity for limit in compiled.arm_joint_limits]),
        lower_limits_rad=np.array([limit.lower for limit in compiled.arm_joint_limits]),
        upper_limits_rad=np.array([limit.upper for limit in compiled.arm_joint_limits]),
        tcp_in_palm_m=tuple(float(v) for v in tcp),
        palm_in_link=palm_frame,
    )


@dataclass
class Scene:
    """Everything one trial simulates."""

    client: int
    robot: RobotBody
    conveyor: Conveyor
    box: Box
    floor_id: int | None
    object_id: int | None = None
    object_name: str = ""
    solver: SoftJointSolver | None = None

    def start(self, arm_q_rad, settings: SolverSettings) -> SoftJointSolver:
        """Put the arm at its start pose, then build the solver (it scales inertia at this pose)."""
        for j, q in zip(self.robot.arm_joints, arm_q_rad):
            p.resetJointState(self.robot.body, j, float(q), physicsClientId=self.client)
        compiled = self.robot.compiled
        table = build_table(self.client, self.robot.body, compiled.soft_joints, compiled.channels)
        self.solver = SoftJointSolver(self.client, table, settings)
        return self.solver

    def add_object(self, spec: ObjectSpec, distance_along_m: float, lateral_m: float, yaw_rad: float,
                   mass_kg: float, friction: float) -> int:
        """Put the object on the moving belt, already at belt speed; it is never put to sleep."""
        position = self.conveyor.point_at(distance_along_m, lateral_m)
        self.object_id = spawn(self.client, spec, position, yaw_rad, mass_kg=mass_kg, friction=friction)
        self.object_name = spec.name
        self.conveyor.match_belt_velocity(self.object_id)
        return self.object_id

    def view(self) -> SceneView:
        """What observers may read."""
        statics = {"conveyor_frame": self.conveyor.frame_id, "belt": self.conveyor.belt_id,
                   "box": self.box.body_id}
        if self.floor_id is not None:
            statics["floor"] = self.floor_id
        objects = {self.object_name: self.object_id} if self.object_id is not None else {}
        return SceneView(client=self.client, robot=self.robot.body, solver=self.solver,
                         compiled=self.robot.compiled, object_ids=objects, static_ids=statics,
                         link_names={i: n for n, i in self.robot.links.items()})

    def close(self) -> None:
        """Disconnect the client."""
        p.disconnect(physicsClientId=self.client)


def build_scene(scenario, belt_speed_m_s: float, episode_duration_s: float, robot_visuals: bool = True) -> Scene:
    """Build floor, conveyor (running at ``belt_speed_m_s``), box and robot in a fresh client
    (the robot's visual shapes only with ``robot_visuals``: physics never reads them)."""
    world = scenario.world
    client = connect(scenario.robot.dt_s, world.gravity_m_s2, scenario.robot.solver_iterations)
    try:
        floor_id = None
        if world.floor:
            floor_id = p.createMultiBody(
                0.0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client), physicsClientId=client)
        belt = world.conveyor
        conveyor = Conveyor(client, ConveyorSpec(
            belt.length_m, belt.width_m, belt.height_m, belt_speed_m_s, tuple(belt.direction_xy),
            tuple(belt.centre_xy_m), belt.belt_friction, episode_duration_s))
        box_config = world.box
        box = Box(client, BoxSpec(tuple(box_config.inner_size_m), box_config.wall_thickness_m,
                                  tuple(box_config.position_m), box_config.yaw_rad, box_config.friction))
        robot = load_robot(client, compile_robot(scenario.robot), scenario.robot.base_xyz_m,
                           scenario.robot.pad_contact(), robot_visuals)
    except BaseException:
        p.disconnect(physicsClientId=client)
        raise
    return Scene(client, robot, conveyor, box, floor_id)


def stop_belt(conveyor: Conveyor) -> None:
    """Stop the belt plate (a scheduled stop at the pick station); objects on it stop by friction."""
    p.resetBaseVelocity(conveyor.belt_id, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                        physicsClientId=conveyor.physics_client)
