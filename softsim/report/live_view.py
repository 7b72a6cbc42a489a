"""Watch a trial in pybullet's GUI (``softsim view``): a trial observer that mirrors the scene.

The trial itself runs in its own headless client, exactly as in a batch (so what you watch is
what the batch computes); this observer opens a second client (the GUI), builds visual copies
of the robot (from the compiled URDF) and of every other body (from their visual shapes), and
at every sample copies the joint positions and body poses across, paced to real time.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import time

import pybullet as p

from softsim.errors import SoftsimError
from softsim.log import body_frames as bf
from softsim.physics.engine import use_broadphase_margin
from softsim.physics.soft_joints import joint_indices_by_name, movable_joints
from softsim.task.observer import SceneView, TrialInfo
from softsim.world.scene import load_robot_body


def open_client(connection_mode: int) -> int:
    """Connect a pybullet client; for the GUI, raise SoftsimError (not crash) where there is no display."""
    if connection_mode == p.GUI:
        if not os.environ.get("DISPLAY"):
            raise SoftsimError("no display (DISPLAY is not set): softsim view needs a graphical session; "
                               "for pictures without one use softsim report")
        if not _x_display_opens():
            raise SoftsimError(f"cannot open the X display {os.environ['DISPLAY']!r}: softsim view needs a "
                               "graphical session; for pictures without one use softsim report")
    try:
        client = p.connect(connection_mode)
    except p.error as error:
        raise SoftsimError(f"cannot open the pybullet GUI: {error}") from None
    if client < 0:
        raise SoftsimError("cannot open the pybullet GUI (pybullet could not connect to the display)")
    use_broadphase_margin()
    return client


def _x_display_opens() -> bool:
    """Whether libX11 can open $DISPLAY (pybullet's GUI exits the process when it cannot)."""
    library = ctypes.util.find_library("X11")
    if library is None:
        return False
    x11 = ctypes.CDLL(library)
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    display = x11.XOpenDisplay(None)
    if not display:
        return False
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    x11.XCloseDisplay(display)
    return True


class LiveViewObserver:
    """Mirrors a running trial into the client ``client`` (a GUI, or DIRECT in tests)."""

    reads_visuals = False  # its robot copy is loaded from the compiled URDF, with its own visuals

    def __init__(self, client: int, sample_period_s: float = 1.0 / 60.0, real_time: bool = True):
        self.client = client
        self.sample_period_s = sample_period_s
        self.real_time = real_time
        self.outcome = ""
        self._copies: list[tuple[bf.BodyFrames, int]] = []

    def on_start(self, info: TrialInfo, scene: SceneView) -> None:
        """Build the visual copies of the scene's bodies in the viewer's client."""
        p.resetSimulation(physicsClientId=self.client)
        use_broadphase_margin()  # pybullet zeroed it for every client, the trial's too
        p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=self.client)
        robot_frames = bf.body_frames(scene.client, scene.robot, scene.link_names)
        robot_copy = load_robot_body(self.client, scene.compiled)
        self._robot = (scene.robot, robot_copy)
        # joints matched by name: the copy's fixed links are merged, the scene's may not be
        source_joints = joint_indices_by_name(scene.client, scene.robot)
        copy_joints = joint_indices_by_name(self.client, robot_copy)
        self._copy_joints = movable_joints(self.client, robot_copy)
        names = {j: name for name, j in copy_joints.items()}
        self._joints = [source_joints[names[j]] for j in self._copy_joints]
        self._copies = [(robot_frames, robot_copy)]
        for name, body in scene.world_bodies().items():
            frames = bf.body_frames(scene.client, body, {-1: name})
            self._copies.append((frames, _visual_copy(scene.client, body, self.client)))
        p.addUserDebugText(f"trial {info.trial}: {info.object_name} (seed {info.seed})", [0, 0, 0.9],
                           textColorRGB=[0, 0, 0], physicsClientId=self.client)
        self._wall_start = time.perf_counter()
        self.on_sample(0.0, scene)

    def on_sample(self, time_s: float, scene: SceneView) -> None:
        """Copy joint positions and body poses across, then wait for real time to catch up."""
        source, copy = self._robot
        for joint, state in zip(self._copy_joints, p.getJointStates(source, self._joints, physicsClientId=scene.client)):
            p.resetJointState(copy, joint, state[0], physicsClientId=self.client)
        for frames, body in self._copies:
            position, orientation = bf.world_poses(scene.client, frames)
            p.resetBasePositionAndOrientation(body, position[0].tolist(), orientation[0].tolist(),
                                              physicsClientId=self.client)
        if self.real_time:
            lag_s = time_s - (time.perf_counter() - self._wall_start)
            if lag_s > 0:
                time.sleep(lag_s)

    def on_event(self, time_s: float, name: str, detail: str) -> None:
        """Show the phase (and the outcome) as text in the viewer."""
        text = f"{name}: {detail}" if detail else name
        if name == "outcome":
            self.outcome = detail
        p.addUserDebugText(text, [0, 0, 0.8], textColorRGB=[0.1, 0.1, 0.6], lifeTime=0 if name == "outcome" else 2.0,
                           physicsClientId=self.client)

    def on_end(self, outcome: str, reason: str, metrics: dict[str, float]) -> None:
        """Keep the copies on screen (the caller closes the viewer)."""
        self.outcome = self.outcome or f"{outcome}: {reason}"


def _visual_copy(source_client: int, body: int, client: int) -> int:
    """A massless, collision-free body with the base link's visual shapes of ``body``."""
    shapes = [s for s in p.getVisualShapeData(body, physicsClientId=source_client) if s[1] == -1]
    if not shapes:
        return p.createMultiBody(baseMass=0.0, physicsClientId=client)
    visuals = []
    for shape in shapes:
        geometry, dimensions, filename = shape[2], shape[3], shape[4].decode()
        options = {"rgbaColor": shape[7], "visualFramePosition": shape[5], "visualFrameOrientation": shape[6]}
        if geometry == p.GEOM_BOX:
            options["halfExtents"] = [d / 2.0 for d in dimensions]
        elif geometry == p.GEOM_SPHERE:
            options["radius"] = dimensions[0]
        elif geometry in (p.GEOM_CYLINDER, p.GEOM_CAPSULE):
            options["length"], options["radius"] = dimensions[0], dimensions[1]
        elif geometry == p.GEOM_MESH:
            options["fileName"], options["meshScale"] = filename, dimensions
        else:
            continue
        visuals.append(p.createVisualShape(geometry, physicsClientId=client, **options))
    if not visuals:
        return p.createMultiBody(baseMass=0.0, physicsClientId=client)
    if len(visuals) == 1:
        return p.createMultiBody(baseMass=0.0, baseVisualShapeIndex=visuals[0], physicsClientId=client)
    # Several shapes: hang the others on massless fixed links at the base's origin.
    count = len(visuals) - 1
    return p.createMultiBody(
        baseMass=0.0, baseVisualShapeIndex=visuals[0], linkMasses=[0.0] * count,
        linkCollisionShapeIndices=[-1] * count, linkVisualShapeIndices=visuals[1:],
        linkPositions=[[0, 0, 0]] * count, linkOrientations=[[0, 0, 0, 1]] * count,
        linkInertialFramePositions=[[0, 0, 0]] * count, linkInertialFrameOrientations=[[0, 0, 0, 1]] * count,
        linkParentIndices=[0] * count, linkJointTypes=[p.JOINT_FIXED] * count,
        linkJointAxis=[[0, 0, 1]] * count, physicsClientId=client)
