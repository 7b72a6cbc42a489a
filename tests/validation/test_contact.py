"""The pads' contact held to Coulomb's law: a block on an incline of pad material sticks below
the friction cone and slides at g (sin theta - mu cos theta) above it."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from softsim.world.contact import PadContact
from softsim.world.scene import connect

MU = 0.8
BLOCK_HALF_M = 0.015
SETTLE_STEPS = 24
DT_S = 1 / 240


def _block_on_incline(pads: PadContact, tan_theta: float, seconds: float) -> float:
    """Distance (m) a 50 g block slides down an incline of pad material in ``seconds``, from rest
    after a short settle. The incline is static and 20 m long, so the block never leaves it."""
    client = connect(DT_S, 9.81, solver_iterations=10)  # as the task's scene
    try:
        tilt = p.getQuaternionFromEuler([0.0, math.atan(tan_theta), 0.0])
        incline = p.createMultiBody(
            0.0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[10.0, 0.5, 0.01], physicsClientId=client),
            baseOrientation=tilt, physicsClientId=client)
        pads.apply(client, incline, [-1])
        up = np.array(p.getMatrixFromQuaternion(tilt)).reshape(3, 3) @ [0.0, 0.0, 0.01 + BLOCK_HALF_M]
        block = p.createMultiBody(
            0.05, p.createCollisionShape(p.GEOM_BOX, halfExtents=[BLOCK_HALF_M] * 3, physicsClientId=client),
            basePosition=up.tolist(), baseOrientation=tilt, physicsClientId=client)
        # the block's own coefficient 1, so the pair's (pybullet multiplies them) is the pad's
        p.changeDynamics(block, -1, lateralFriction=1.0, spinningFriction=0.0, rollingFriction=0.0,
                         physicsClientId=client)
        for _ in range(SETTLE_STEPS):
            p.stepSimulation(physicsClientId=client)
        start = np.array(p.getBasePositionAndOrientation(block, physicsClientId=client)[0])
        for _ in range(round(seconds / DT_S)):
            p.stepSimulation(physicsClientId=client)
        end = np.array(p.getBasePositionAndOrientation(block, physicsClientId=client)[0])
        return float(np.linalg.norm(end - start))
    finally:
        p.disconnect(physicsClientId=client)


def test_anchored_pads_hold_a_block_just_inside_the_friction_cone():
    """At 90 % of the friction limit the block must not move. pybullet's friction alone acts on
    velocities and lets it creep (about 2 mm in 2 s); anchored, it stays within 0.05 mm."""
    creep_m = _block_on_incline(PadContact(MU, anchor=True), 0.9 * MU, seconds=2.0)
    assert creep_m < 5e-5
    assert _block_on_incline(PadContact(MU, anchor=False), 0.9 * MU, seconds=2.0) > 10 * creep_m


@pytest.mark.parametrize("tan_theta", [1.2 * MU, 2.0 * MU])
def test_anchored_pads_let_a_block_past_the_cone_slide_at_the_coulomb_rate(tan_theta):
    """Past the limit an anchor must let go: the block slides as 1/2 a t^2 with
    a = g (sin theta - mu cos theta), from rest after the settle (whose slide is added)."""
    theta = math.atan(tan_theta)
    accel = 9.81 * (math.sin(theta) - MU * math.cos(theta))
    settle_s, seconds = SETTLE_STEPS * DT_S, 0.5
    expected_m = 0.5 * accel * ((settle_s + seconds) ** 2 - settle_s**2)
    assert _block_on_incline(PadContact(MU, anchor=True), tan_theta, seconds) == pytest.approx(expected_m, rel=0.02)
