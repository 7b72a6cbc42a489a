"""The divergence guard: a trial that blows up stops with a reason, never a silent NaN.

pybullet clamps joint speeds (100 rad/s by default), which hides a blow-up as a finger spinning
at the clamp; the solver raises that clamp and this guard checks the soft joints itself after
every step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softsim.errors import Diverged


@dataclass(frozen=True)
class GuardLimits:
    """What counts as diverged.

    ``max_speed`` bounds every soft DOF's speed (rad/s; m/s for stretch). A blow-up passes a
    thousand within a step or two; real motion stays below, though not by much at the extreme:
    the light tip segment of the realistic finger released undamped into a full-pressure step
    whips chaotically, and scipy's DOP853 reaches 935 rad/s there. ``max_energy_j`` bounds the fingers'
    elastic plus kinetic energy: more than the energy stored with every joint bent by pi (times
    a margin) cannot have come from the pressure.
    """

    max_speed: float = 1000.0
    max_energy_j: float = np.inf


def check(q, v, energy_j: float, limits: GuardLimits, names, time_s: float) -> None:
    """Raise Diverged if the soft-joint state ``q``, ``v`` or its energy is out of bounds.

    The common case costs two comparisons: a NaN anywhere makes the energy (or the top speed)
    NaN, and NaN fails every ``<=``; only then is the culprit looked for.
    """
    top_speed = float(np.abs(v).max())
    if top_speed <= limits.max_speed and energy_j <= limits.max_energy_j:
        return
    check_finite(q, v, names, time_s)
    worst = int(np.argmax(np.abs(v)))
    if top_speed > limits.max_speed:
        raise Diverged(
            f"joint speed {top_speed:.3g} past the bound {limits.max_speed:g}", time_s, names[worst]
        )
    raise Diverged(
        f"finger energy {energy_j:.3g} J grew past {limits.max_energy_j:.3g} J with no input to"
        " match",
        time_s,
        names[worst],
    )


def check_finite(q, v, names, time_s: float) -> None:
    """Raise Diverged if the soft-joint state ``q``, ``v`` holds a NaN or an inf."""
    bad = ~(np.isfinite(q) & np.isfinite(v))
    if bad.any():
        raise Diverged("non-finite joint state (NaN or inf)", time_s, names[int(np.argmax(bad))])
