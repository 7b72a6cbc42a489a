"""softsim's pybullet clients: the broadphase margin they run with, and that it leaves contact alone."""

import numpy as np
import pybullet as p
import pytest

from softsim.physics import engine


def test_every_softsim_client_runs_with_the_broadphase_margin_and_a_reset_world_gets_it_back():
    client = engine.connect()
    try:
        assert engine.broadphase_margin_m() == engine.BROADPHASE_MARGIN_M
        p.resetSimulation(physicsClientId=client)  # pybullet zeroes it for the whole process
        assert engine.broadphase_margin_m() == 0.0
        assert engine.use_broadphase_margin()
        assert engine.broadphase_margin_m() == engine.BROADPHASE_MARGIN_M
    finally:
        p.disconnect(client)


def test_a_library_without_the_symbol_is_left_alone(tmp_path, monkeypatch):
    not_elf = tmp_path / "not_a_library.so"
    not_elf.write_bytes(b"plain text, no ELF header")
    assert engine._symbol_offset(str(not_elf), "gDbvtMargin", size=8) is None
    assert engine._symbol_offset(p.__file__, "gDbvtMargin", size=4) is None  # it is a double
    monkeypatch.setattr(engine, "_broadphase_margin_address", lambda: None)
    assert not engine.use_broadphase_margin()
    assert engine.broadphase_margin_m() is None


def _boxes_tumbling_onto_a_floor(margin_m: float) -> tuple[np.ndarray, list[int]]:
    """Poses after 2 s of eight boxes dropped in a heap onto a floor, and the contact count per step."""
    client = engine.connect()
    try:
        assert engine.use_broadphase_margin(margin_m)
        p.setGravity(0, 0, -9.81, physicsClientId=client)
        p.setPhysicsEngineParameter(fixedTimeStep=1 / 240, deterministicOverlappingPairs=1, physicsClientId=client)
        floor = p.createCollisionShape(p.GEOM_BOX, halfExtents=[1, 1, 0.05], physicsClientId=client)
        p.createMultiBody(0, floor, basePosition=[0, 0, -0.05], physicsClientId=client)
        box = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.02, 0.015, 0.01], physicsClientId=client)
        rng = np.random.default_rng(3)
        bodies = [p.createMultiBody(0.05, box, basePosition=[*rng.uniform(-0.03, 0.03, 2), 0.03 + 0.025 * i],
                                    baseOrientation=p.getQuaternionFromEuler(rng.uniform(-1, 1, 3)),
                                    physicsClientId=client) for i in range(8)]
        contacts = []
        for _ in range(480):
            p.stepSimulation(physicsClientId=client)
            contacts.append(len(p.getContactPoints(physicsClientId=client)))
        poses = np.array([np.concatenate(p.getBasePositionAndOrientation(b, physicsClientId=client)) for b in bodies])
        return poses, contacts
    finally:
        p.disconnect(client)
        engine.use_broadphase_margin()


def test_the_broadphase_margin_makes_the_same_contacts():
    """A pile of boxes settling: pybullet's own margin (0) and softsim's make the same contacts
    at every step and leave the boxes where they leave them."""
    poses_default, contacts_default = _boxes_tumbling_onto_a_floor(0.0)
    poses_margin, contacts_margin = _boxes_tumbling_onto_a_floor(engine.BROADPHASE_MARGIN_M)
    assert contacts_margin == contacts_default
    assert poses_margin == pytest.approx(poses_default, abs=1e-9)
