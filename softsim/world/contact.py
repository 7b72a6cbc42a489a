"""How the finger pads and the palm touch things: Coulomb friction, with pybullet's friction anchors.

pybullet's friction rows act on velocities only. A contact that should stick therefore creeps a
little at every step: measured, a 50 g block on an incline at 90 % of its friction limit crept
1.3 mm in 2 s at 1/240 s, and an object held in the default task crept a median 4.4 mm in the
palm. With friction anchors (Bullet's ``BT_CONTACT_FLAG_FRICTION_ANCHOR``) a contact point
whose friction stays inside the cone keeps its place on both bodies from step to step, and its
friction rows also pull the two bodies back to it: the same block crept 0.001 mm. A point whose
friction reaches mu times its normal force is replaced by the new one, i.e. it slides, and the
friction impulse stays bounded by mu times the normal impulse either way. The price: anchored
points stay in the contact manifolds, so pybullet solves more contact rows, 16 % more
instructions in its step over the default trial (docs/world.md, "Contact").
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import pybullet as p


@dataclass(frozen=True)
class PadContact:
    """The contact of the robot's pads: ``friction`` coefficient (pybullet multiplies it with the
    other body's), and whether sticking contacts are anchored (``anchor``)."""

    friction: float = 1.0
    anchor: bool = True

    def apply(self, client: int, body: int, links: Iterable[int]) -> None:
        """Give these links of ``body`` (-1 is its base) this contact."""
        for link in sorted(links):
            p.changeDynamics(body, link, lateralFriction=self.friction, frictionAnchor=int(self.anchor),
                             physicsClientId=client)
