"""The planner: IK at the task's waypoints, residual checked, and smooth joint trajectories.

Waypoints are fingertip-centre ("TCP") positions with the palm facing down, turned by a yaw
about z; the palm frame is placed so that the straight fingertips' centre (``tcp_in_palm_m``,
from the compiled robot) is at the TCP. IK is a Levenberg-Marquardt
iteration of our own on the arm-only model of the robot (``softsim.world.scene.arm_urdf_text``:
the fingers are not in the palm's chain), within the joint limits, from an explicit seed (the
previous knot), so the answer depends only on the waypoint and the seed; the forward kinematics
of every solution is checked, and a residual above ``IK_TOLERANCE_M`` or
``IK_ORIENTATION_TOLERANCE_RAD`` is an error.

Motions are of two kinds, both sampled once at the physics step before the trial starts:

- ``line``: the TCP moves along a straight segment (descend, lift, lower, retreat); IK at knots
  every ``LINE_KNOT_SPACING_M``, joints interpolated between knots, a minimum-jerk time law;
- ``joint``: a minimum-jerk (quintic) move in joint space (the transfer).

Each motion's duration is the least that keeps every joint within the speed and acceleration
limits (``robot.max_joint_speed_fraction`` of the URDF speed, ``robot.max_joint_accel_rad_s2``),
and at least ``task.min_segment_s``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from softsim.errors import SoftsimError
from softsim.physics.soft_joints import joint_indices_by_name, link_indices_by_name, movable_joints
from softsim.source import SourceDocument
from softsim.world.scene import compile_robot, connect, frame_pose, load_arm_body, load_robot

IK_TOLERANCE_M = 1e-3
IK_ORIENTATION_TOLERANCE_RAD = 0.02
IK_STOP_M = 1e-6
IK_STOP_RAD = 1e-5
"""The IK iterates until the palm is this close (a thousandth of the tolerances: converged, not
merely accepted); from the previous knot that takes two iterations."""
IK_MAX_ITERATIONS = 100
IK_MIN_DAMPING = 1e-6
"""Levenberg-Marquardt damping after a good step, added to J^T J (eigenvalues about 0.04-3 at the
task's poses): small enough for Gauss-Newton convergence, large enough for a finite step at a
singular pose."""
LINE_KNOT_SPACING_M = 0.01
MIN_JERK_PEAK_SPEED = 1.875  # peak of ds/dt times T for s(t) = 10 u^3 - 15 u^4 + 6 u^5
MIN_JERK_PEAK_ACCEL = 5.7735  # peak of d2s/dt2 times T^2


@dataclass(frozen=True)
class Waypoint:
    """A TCP position (m, world) with the palm down, turned by ``yaw_rad``."""

    name: str
    tcp_xyz_m: tuple[float, float, float]
    yaw_rad: float


def _pose_error(got, target) -> np.ndarray:
    """Position (m) and rotation vector (rad) from pose ``got`` to pose ``target``, world frame."""
    _, turn = p.multiplyTransforms((0.0, 0.0, 0.0), target[1], *p.invertTransform((0.0, 0.0, 0.0), got[1]))
    axis, w = np.array(turn[:3]), turn[3]
    if w < 0.0:  # the same rotation the short way round
        axis, w = -axis, -w
    sine = float(np.linalg.norm(axis))
    # atan2 of the vector part keeps small angles exact: an arccos of w (pybullet's
    # getAxisAngleFromQuaternion) is off by up to 1e-3 rad on pybullet's float32 link orientations
    rotation = axis * (2.0 * math.atan2(sine, w) / sine) if sine > 0.0 else np.zeros(3)
    return np.concatenate([np.subtract(target[0], got[0]), rotation])


class Kinematics:
    """IK and FK of a robot's arm, on the arm-only body ``arm_body`` in the robot's client.

    Only ``forward`` moves the arm-only body, and it sets every arm joint, so no answer depends on
    an earlier call; the robot itself is never moved.
    """

    def __init__(self, robot, arm_body: int, home_rad):
        self.robot = robot
        self.client = robot.client
        self.body = arm_body
        self.home_rad = np.asarray(home_rad, float)
        joints = joint_indices_by_name(self.client, arm_body)
        self._joints = [joints[name] for name in robot.compiled.arm_joint_names]
        movable = movable_joints(self.client, arm_body)
        self._columns = [movable.index(j) for j in self._joints]  # calculateJacobian's joint order
        palm = robot.palm_in_link
        self._palm_link = link_indices_by_name(self.client, arm_body)[palm.carrier]
        inertial = p.getLinkState(arm_body, self._palm_link, physicsClientId=self.client)[2:4]
        # calculateJacobian takes the point in the link's centre-of-mass frame, not its URDF frame
        self._palm_in_com = p.multiplyTransforms(*p.invertTransform(*inertial), palm.xyz_m, palm.quat_xyzw)[0]

    def palm_pose(self, waypoint: Waypoint):
        """Palm frame position and orientation for a waypoint: palm down (its axes the world's,
        turned by the yaw), the TCP at the waypoint."""
        cos, sin = math.cos(waypoint.yaw_rad), math.sin(waypoint.yaw_rad)
        x, y, z = self.robot.tcp_in_palm_m  # turned by the yaw (pybullet's rotateVector is float32)
        offset = (cos * x - sin * y, sin * x + cos * y, z)
        return tuple(np.subtract(waypoint.tcp_xyz_m, offset)), p.getQuaternionFromEuler([0.0, 0.0, waypoint.yaw_rad])

    def forward(self, q_rad):
        """Palm frame pose (world position, xyzw orientation) at arm joints ``q_rad``."""
        p.resetJointStatesMultiDof(self.body, self._joints, [[float(q)] for q in q_rad],
                                   physicsClientId=self.client)
        return frame_pose(self.client, self.body, self._palm_link, self.robot.palm_in_link)

    def _jacobian(self, q_rad) -> np.ndarray:
        """The palm frame's 6 x 6 Jacobian (linear rows, then angular) at arm joints ``q_rad``."""
        positions = np.zeros(len(self._columns))
        positions[self._columns] = q_rad
        zeros = [0.0] * len(positions)
        linear, angular = p.calculateJacobian(self.body, self._palm_link, self._palm_in_com, positions.tolist(),
                                              zeros, zeros, physicsClientId=self.client)
        return np.vstack([linear, angular])[:, self._columns]

    def solve(self, waypoint: Waypoint, seed_rad) -> tuple[np.ndarray, float, float]:
        """Arm joints reaching ``waypoint`` from ``seed_rad`` within the joint limits; with the
        position and angle residuals of their forward kinematics.

        Levenberg-Marquardt on the six pose errors: a damped Gauss-Newton step, clipped to the
        limits, is kept only if it lowers the error (the damping then shrinks; otherwise it grows
        and the step is tried again shorter), until ``IK_STOP_M``/``IK_STOP_RAD`` or
        ``IK_MAX_ITERATIONS``.
        """
        target = self.palm_pose(waypoint)
        lower, upper = self.robot.lower_limits_rad, self.robot.upper_limits_rad
        q = np.clip(np.asarray(seed_rad, float), lower, upper)
        error = _pose_error(self.forward(q), target)
        damping = IK_MIN_DAMPING
        for _ in range(IK_MAX_ITERATIONS):
            if np.linalg.norm(error[:3]) <= IK_STOP_M and np.linalg.norm(error[3:]) <= IK_STOP_RAD:
                break
            jacobian = self._jacobian(q)
            step = np.linalg.solve(jacobian.T @ jacobian + damping * np.eye(len(q)), jacobian.T @ error)
            trial = np.clip(q + step, lower, upper)
            trial_error = _pose_error(self.forward(trial), target)
            if trial_error @ trial_error < error @ error:
                q, error, damping = trial, trial_error, max(damping / 10.0, IK_MIN_DAMPING)
            else:
                damping *= 10.0
        return q, float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))

    def reach(self, waypoint: Waypoint, seed_rad) -> np.ndarray:
        """IK with the residuals checked (the joints are within their limits by construction);
        SoftsimError naming the waypoint otherwise."""
        return self._checked(waypoint, *self.solve(waypoint, seed_rad))

    def reach_anyhow(self, waypoint: Waypoint, seed_rad) -> np.ndarray:
        """IK of a waypoint that a joint-space move goes to (a plan's first, from the home pose;
        the transfer's end): from ``seed_rad``; where that does not converge, the converged
        answer nearest the seed among those from ``IK_RESTARTS`` fixed seeds. Its branch may
        differ from the seed's; a straight-line motion from it follows it."""
        solution = self.solve(waypoint, seed_rad)
        if _converged(*solution[1:]):
            return solution[0]
        lower, upper = (np.clip(limit, -math.pi, math.pi) for limit in
                        (self.robot.lower_limits_rad, self.robot.upper_limits_rad))
        seeds = np.random.default_rng(IK_RESTART_SEED).uniform(lower, upper, (IK_RESTARTS, len(lower)))
        answers = [self.solve(waypoint, seed) for seed in seeds]
        converged = [answer for answer in answers if _converged(*answer[1:])]
        if converged:
            return min(converged, key=lambda answer: float(np.linalg.norm(answer[0] - seed_rad)))[0]
        return self._checked(waypoint, *solution)

    def _checked(self, waypoint: Waypoint, q: np.ndarray, position_error: float, angle_error: float) -> np.ndarray:
        if not _converged(position_error, angle_error):
            raise SoftsimError(
                f"the arm cannot reach waypoint {waypoint.name!r} at "
                f"({', '.join(f'{v:.3f}' for v in waypoint.tcp_xyz_m)}) m with the palm down: IK "
                f"residual {position_error * 1000:.1f} mm, {math.degrees(angle_error):.1f} deg",
                field_path=waypoint.name)
        return q


def _converged(position_error_m: float, angle_error_rad: float) -> bool:
    return position_error_m <= IK_TOLERANCE_M and angle_error_rad <= IK_ORIENTATION_TOLERANCE_RAD


@dataclass(frozen=True)
class Motion:
    """One planned arm motion: joint positions and velocities sampled at the physics step."""

    name: str
    q_rad: np.ndarray  # (steps, 6)
    qd_rad_s: np.ndarray  # (steps, 6)

    @property
    def steps(self) -> int:
        return len(self.q_rad)


def _min_jerk(steps: int):
    """s and ds/du of the minimum-jerk law at ``steps`` samples u in (0, 1]."""
    u = np.arange(1, steps + 1) / steps
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    ds = 30 * u**2 - 60 * u**3 + 30 * u**4
    return s, ds


def _duration_s(span_rad: np.ndarray, speed_limit, accel_limit: float, minimum_s: float) -> float:
    """Least duration of a minimum-jerk move covering ``span_rad`` (per joint) within the limits."""
    span = np.abs(span_rad)
    t_speed = float(np.max(MIN_JERK_PEAK_SPEED * span / speed_limit))
    t_accel = float(np.max(np.sqrt(MIN_JERK_PEAK_ACCEL * span / accel_limit)))
    return max(minimum_s, t_speed, t_accel)


def joint_motion(name: str, q0, q1, dt_s: float, speed_limit, accel_limit: float, minimum_s: float) -> Motion:
    """A minimum-jerk move from q0 to q1 in joint space."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    duration = _duration_s(q1 - q0, speed_limit, accel_limit, minimum_s)
    steps = max(1, math.ceil(duration / dt_s))
    s, ds = _min_jerk(steps)
    duration = steps * dt_s
    return Motion(name, q0 + np.outer(s, q1 - q0), np.outer(ds / duration, q1 - q0))


def line_motion(name: str, kinematics: Kinematics, start: Waypoint, end: Waypoint, q_start, dt_s: float,
                speed_limit, accel_limit: float, minimum_s: float) -> tuple[Motion, np.ndarray]:
    """A straight TCP line from ``start`` to ``end``; returns the motion and the end joints."""
    a, b = np.asarray(start.tcp_xyz_m), np.asarray(end.tcp_xyz_m)
    knots = max(2, math.ceil(np.linalg.norm(b - a) / LINE_KNOT_SPACING_M) + 1)
    fractions = np.linspace(0.0, 1.0, knots)
    path = [np.asarray(q_start, float)]
    for f in fractions[1:]:
        point = Waypoint(end.name if f == 1.0 else f"{end.name} {KNOT_SUFFIX}", tuple(a + f * (b - a)),
                         start.yaw_rad + f * (end.yaw_rad - start.yaw_rad))
        path.append(kinematics.reach(point, path[-1]))
    path = np.array(path)
    # joint-space slope per unit of s, worst over the pieces, bounds speed and acceleration
    slope = np.max(np.abs(np.diff(path, axis=0)), axis=0) * (knots - 1)
    duration = _duration_s(slope, speed_limit, accel_limit, minimum_s)
    steps = max(1, math.ceil(duration / dt_s))
    duration = steps * dt_s
    s, ds = _min_jerk(steps)
    q = np.column_stack([np.interp(s, fractions, path[:, j]) for j in range(path.shape[1])])
    piece = np.minimum((s * (knots - 1)).astype(int), knots - 2)
    qd = (path[piece + 1] - path[piece]) * (knots - 1) * (ds / duration)[:, None]
    return Motion(name, q, qd), path[-1]


def hold(name: str, q, steps: int) -> Motion:
    """The arm holding still at ``q`` for ``steps`` steps."""
    q = np.asarray(q, float)
    return Motion(name, np.tile(q, (steps, 1)), np.zeros((steps, len(q))))


@dataclass(frozen=True)
class TaskGeometry:
    """The waypoints of one object's pick and place, from the scenario alone."""

    approach: Waypoint
    grasp: Waypoint
    lift: Waypoint
    above_box: Waypoint
    release: Waypoint
    retreat: Waypoint


def task_geometry(scenario, object_index: int, object_spec) -> TaskGeometry:
    """Waypoints for picking object ``object_index`` at the station and placing it in the box.

    The TCP is the fingertips' centre (straight fingers). At the grasp the fingertips are at the
    object's grasp height minus ``task.tip_below_grasp_m`` (never below ``min_tip_height_m``
    above the belt); the approach is ``approach_clearance_m`` above the object's top; the lift
    rises ``lift_clearance_m``; the release is ``release_tip_height_m`` above the box rim.
    """
    task = scenario.task
    entry = scenario.objects[object_index]
    belt = scenario.world.conveyor
    yaw = math.atan2(belt.direction_xy[1], belt.direction_xy[0]) + entry.yaw_rad
    grasp_height = entry.grasp_height_m if entry.grasp_height_m is not None else object_spec.grasp_height_m
    station = _belt_point(belt, scenario.schedule.station_distance_m, 0.0)
    ox, oy = entry.grasp_offset_m
    centre = (station[0] + math.cos(yaw) * ox - math.sin(yaw) * oy,
              station[1] + math.sin(yaw) * ox + math.cos(yaw) * oy)
    palm_yaw = yaw + entry.grasp_yaw_rad
    tip_z = belt.height_m + max(task.min_tip_height_m, grasp_height - task.tip_below_grasp_m)
    approach_z = belt.height_m + object_spec.height_m + task.approach_clearance_m
    box = scenario.world.box
    place_xy = task.place_xy_m if task.place_xy_m is not None else box.position_m[:2]
    release_z = box.position_m[2] + box.inner_size_m[2] + task.release_tip_height_m
    transfer_z = max(task.transfer_height_m, release_z)
    lift_z = tip_z + task.lift_clearance_m
    place_yaw = box.yaw_rad + entry.grasp_yaw_rad
    return TaskGeometry(
        approach=Waypoint("approach", (*centre, max(approach_z, tip_z)), palm_yaw),
        grasp=Waypoint("grasp", (*centre, tip_z), palm_yaw),
        lift=Waypoint("lift", (*centre, lift_z), palm_yaw),
        above_box=Waypoint("transfer", (*place_xy, transfer_z), place_yaw),
        release=Waypoint("release", (*place_xy, release_z), place_yaw),
        retreat=Waypoint("retreat", (*place_xy, release_z + task.retreat_height_m), place_yaw),
    )


def _belt_point(belt, distance_along_m: float, lateral_m: float):
    """World xy of a belt point (as Conveyor.point_at, without a pybullet world)."""
    along = distance_along_m - belt.length_m / 2.0
    dx, dy = belt.direction_xy
    return (belt.centre_xy_m[0] + along * dx - lateral_m * dy, belt.centre_xy_m[1] + along * dy + lateral_m * dx)


@dataclass(frozen=True)
class ArmPlan:
    """Joint paths of every arm motion of a trial, and the start pose."""

    start_rad: np.ndarray
    descend: Motion
    lift: Motion
    transfer: Motion
    lower: Motion
    retreat: Motion


def plan_arm(scenario, kinematics: Kinematics, geometry: TaskGeometry) -> ArmPlan:
    """IK at every waypoint and the motions between them (SoftsimError if any is unreachable)."""
    robot = scenario.robot
    dt = robot.dt_s
    speed = kinematics.robot.speed_limits_rad_s * robot.max_joint_speed_fraction
    accel = robot.max_joint_accel_rad_s2
    minimum = scenario.task.min_segment_s
    start = kinematics.reach_anyhow(geometry.approach, kinematics.home_rad)
    descend, q_grasp = line_motion("approach", kinematics, geometry.approach, geometry.grasp, start, dt,
                                   speed, accel, minimum)
    lift, q_lift = line_motion("lift", kinematics, geometry.grasp, geometry.lift, q_grasp, dt, speed, accel,
                               minimum)
    q_above = kinematics.reach_anyhow(geometry.above_box, q_lift)
    transfer = joint_motion("transfer", q_lift, q_above, dt, speed, accel, minimum)
    lower, q_release = line_motion("transfer", kinematics, geometry.above_box, geometry.release, q_above, dt,
                                   speed, accel, minimum)
    retreat, _ = line_motion("retreat", kinematics, geometry.release, geometry.retreat, q_release, dt,
                             speed, accel, minimum)
    return ArmPlan(start, descend, lift, transfer, lower, retreat)


HOME_RAD = (0.0, 0.0, -1.0, 0.0, 1.0, 0.0)
"""First seed of each plan's first IK (the xArm 6 elbow up, wrist down), rad: the rest of the
plan follows its branch."""
IK_RESTARTS = 32
IK_RESTART_SEED = 0
"""Seeds the first IK tries after the home pose, drawn uniformly within the joint limits (a
continuous joint's within +-pi) by a fixed generator: the home pose suits the xArm 6, and
another arm's (a UR5 from DH parameters) first waypoint lies on a branch it does not lead to."""


def _kinematics(robot_config, gravity_m_s2: float) -> Kinematics:
    """A private client for planning (one per process and compiled robot): the robot, for its
    limits, frames and tip depth, and its arm-only body, which the IK works on."""
    return _kinematics_of(compile_robot(robot_config), robot_config, gravity_m_s2)


@functools.lru_cache(maxsize=4)
def _kinematics_of(compiled, robot_config, gravity_m_s2: float) -> Kinematics:
    client = connect(robot_config.dt_s, gravity_m_s2)
    robot = load_robot(client, compiled, robot_config.base_xyz_m, robot_config.pad_contact(), visuals=False)
    return Kinematics(robot, load_arm_body(client, compiled, robot_config.base_xyz_m), HOME_RAD)


def plan_for(scenario, object_index: int) -> ArmPlan:
    """The arm plan of an object of the scenario (the same for all its trials: the planner knows
    only the scenario, not the trial's random draws); cached per process, whatever the trial
    count and seed (a batch's ``--trials`` and ``--seed`` reuse the plans made at load)."""
    from softsim.task.trial import object_spec

    # the robot and the object as compiled and read now (a file edited since is read again)
    kinematics = _kinematics(scenario.robot, scenario.world.gravity_m_s2)
    spec = object_spec(scenario.objects[object_index])
    return _plan(scenario.model_copy(update={"trials_per_object": 1, "seed": 0}), object_index, kinematics, spec)


@functools.lru_cache(maxsize=64)
def _plan(scenario, object_index: int, kinematics: Kinematics, spec) -> ArmPlan:
    return plan_arm(scenario, kinematics, task_geometry(scenario, object_index, spec))


def check_reach(scenario, document: SourceDocument) -> None:
    """Before any trial: box within reach and every waypoint of every object reachable.

    Raises a SoftsimError located at the scenario field the failing waypoint comes from.
    """
    from softsim.task.trial import object_spec

    kinematics = _kinematics(scenario.robot, scenario.world.gravity_m_s2)
    box = scenario.world.box
    shoulder, reach_m = _arm_reach_m(kinematics)
    centre = np.array([*box.position_m[:2], box.position_m[2] + box.inner_size_m[2]])
    distance = float(np.linalg.norm(centre - shoulder))
    if distance > reach_m:
        raise document.error(("world", "box", "position_m"),
                             f"the box is outside the arm's reach ({distance:.2f} m from the "
                             f"shoulder, reach at most {reach_m:.2f} m)")
    for index, entry in enumerate(scenario.objects):
        try:
            object_spec(entry)
        except SoftsimError as error:
            raise document.error(("objects", index, "object"), error.message) from None
        try:
            plan_for(scenario, index)
        except SoftsimError as error:
            raise document.error(_waypoint_field(error.field_path, scenario), error.message) from None


KNOT_SUFFIX = "(on the line to it)"
"""Names a point of a straight-line motion after the waypoint it leads to."""


def _waypoint_field(waypoint_name: str, scenario) -> tuple:
    """The scenario field a waypoint's position (or a line's point leading to it) comes from."""
    waypoint_name = waypoint_name.removesuffix(f" {KNOT_SUFFIX}")
    if waypoint_name in ("transfer", "release", "retreat"):
        return ("task", "place_xy_m") if scenario.task.place_xy_m is not None else ("world", "box", "position_m")
    if waypoint_name == "lift":
        return ("task", "lift_clearance_m")
    if waypoint_name == "approach":
        return ("task", "approach_clearance_m")
    return ("schedule", "station_distance_m")


def _arm_reach_m(kinematics: Kinematics) -> tuple[np.ndarray, float]:
    """Shoulder position and an upper bound of the reach from it (m).

    The shoulder is the second arm joint's origin; the bound is the sum of the distances between
    successive joint origins down to the palm, plus the straight fingers (triangle inequality).
    """
    robot = kinematics.robot  # at its load pose: the planner never moves it
    points = [np.array(p.getLinkState(robot.body, link, computeForwardKinematics=True,
                                      physicsClientId=robot.client)[4]) for link in robot.arm_joints[1:]]
    points.append(np.array(robot.palm_pose()[0]))
    length = sum(float(np.linalg.norm(b - a)) for a, b in zip(points, points[1:]))
    return points[0], length + robot.tip_depth_m
