"""Pictures of a trial rendered with pybullet's TinyRenderer (software, no display needed).

:class:`SnapshotObserver` is a trial observer: it renders one frame at every task event (the
phase changes and the outcome) and, if ``frame_period_s`` is given, one every that many seconds
of simulated time for an animation. The camera is fixed for the whole trial, aimed at the middle
of the robot (every link), the objects and the box as they stand when the trial starts, far
enough back that the sphere around their bounding box fits the picture. The sphere leaves room
above the box for the arm to rise as it lifts and carries (4 cm over its start in the default
scenario, whose box is 0.56 m high and sphere 0.51 m in radius), so the arm's tip, gripper and
object stay in view through the trial.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from softsim.task.observer import SceneView, TrialInfo

NO_SAMPLES_PERIOD_S = 1e6
"""Sample period asked of the trial loop when only event frames are wanted (one sample at most)."""
VERTICAL_FIELD_OF_VIEW_DEG = 50.0


@dataclass(frozen=True)
class Frame:
    """One rendered picture: simulated time (s), what it shows, RGB pixels (height, width, 3)."""

    time_s: float
    label: str
    rgb: np.ndarray


class SnapshotObserver:
    """Renders frames of a trial at its events (and periodically, for an animation)."""

    def __init__(self, width_px: int = 480, height_px: int = 360, frame_period_s: float | None = None,
                 yaw_deg: float = 50.0, pitch_deg: float = -30.0):
        if frame_period_s is not None and not frame_period_s > 0:
            raise ValueError(f"frame period must be > 0 s, got {frame_period_s}")
        self.width_px = width_px
        self.height_px = height_px
        self.frame_period_s = frame_period_s
        self.sample_period_s = frame_period_s if frame_period_s is not None else NO_SAMPLES_PERIOD_S
        self.yaw_deg = yaw_deg
        self.pitch_deg = pitch_deg
        self.event_frames: list[Frame] = []
        self.animation_frames: list[Frame] = []
        self._scene: SceneView | None = None

    def on_start(self, info: TrialInfo, scene: SceneView) -> None:
        """Fix the camera on the scene as it stands now."""
        self._scene = scene
        low, high = _scene_bounds(scene)
        target = (low + high) / 2.0
        radius_m = float(np.linalg.norm(high - low)) / 2.0
        aspect = self.width_px / self.height_px
        half_fov_rad = math.radians(VERTICAL_FIELD_OF_VIEW_DEG / 2.0)
        if aspect < 1.0:  # a portrait picture is narrower across than up
            half_fov_rad = math.atan(aspect * math.tan(half_fov_rad))
        distance_m = radius_m / math.sin(half_fov_rad)  # the sphere touches the narrower edges
        self._view = p.computeViewMatrixFromYawPitchRoll(target.tolist(), distance_m, self.yaw_deg,
                                                         self.pitch_deg, 0.0, 2, physicsClientId=scene.client)
        self._projection = p.computeProjectionMatrixFOV(VERTICAL_FIELD_OF_VIEW_DEG, aspect, 0.02,
                                                        10.0 * distance_m, physicsClientId=scene.client)

    def on_sample(self, time_s: float, scene: SceneView) -> None:
        """Render an animation frame (only when a frame period was asked for)."""
        if self.frame_period_s is not None:
            self.animation_frames.append(Frame(time_s, f"{time_s:.2f} s", self._render()))

    def on_event(self, time_s: float, name: str, detail: str) -> None:
        """Render a frame labelled with the event."""
        label = f"{name} ({detail})" if name == "outcome" and detail else name
        self.event_frames.append(Frame(time_s, label, self._render()))

    def on_end(self, outcome: str, reason: str, metrics: dict[str, float]) -> None:
        """Let go of the scene (the trial closes its client)."""
        self._scene = None

    def _render(self) -> np.ndarray:
        width, height, rgba, _, _ = p.getCameraImage(
            self.width_px, self.height_px, self._view, self._projection, shadow=1,
            lightDirection=[0.5, -0.4, 1.0], renderer=p.ER_TINY_RENDERER, physicsClientId=self._scene.client)
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()


def _scene_bounds(scene: SceneView) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest corners (m) of the robot's links, the objects and the box.

    pybullet's AABB of a body alone is its base link's: the arm's links are asked one by one.
    """
    client = scene.client
    robot_links = range(-1, p.getNumJoints(scene.robot, physicsClientId=client))
    boxes = [p.getAABB(scene.robot, link, physicsClientId=client) for link in robot_links]
    boxes += [p.getAABB(body, physicsClientId=client) for body in scene.object_ids.values()]
    boxes += [p.getAABB(body, physicsClientId=client) for name, body in scene.static_ids.items() if name == "box"]
    corners = np.array([corner for box in boxes for corner in box])
    return corners.min(axis=0), corners.max(axis=0)


def gif_bytes(frames: list[Frame], frame_period_s: float) -> bytes:
    """Frames as an animated GIF playing in real time (Pillow)."""
    from PIL import Image

    if not frames:
        raise ValueError("no frames to animate")
    images = [Image.fromarray(frame.rgb) for frame in frames]
    duration_ms = max(20, int(math.floor(1000.0 * frame_period_s)))
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=duration_ms,
                   loop=0, optimize=True)
    return buffer.getvalue()
