"""Pneumatic actuation: channel pressure with a first-order lag, and the rest angles it sets.

A pressurised PneuNet finger bends as if its rest curvature changed: each bend DOF's rest angle
becomes ``rest + bend_share * theta_tip(P)``, where theta_tip is the channel's calibrated
pressure-to-bending map (the free tip bending angle). With uniform shares (1/N) the free finger
settles into a circular arc through that tip angle.
"""

from __future__ import annotations

import numpy as np

from softsim.physics.bending_map import BendingMap
from softsim.physics.soft_joints import SoftJointTable


class ChannelBank:
    """Pressures of a gripper's air channels, driven toward commanded values.

    Pressure follows the command through a first-order lag (time constant ``lag_s`` of the
    channel; 0 means instantaneous), integrated exactly over each step, and stays within
    [0, max_pressure_pa].
    """

    def __init__(self, table: SoftJointTable):
        self._table = table
        self._maps = [BendingMap(c.model, c.parameters) for c in table.channels]
        self.max_pressure_pa = np.array([c.max_pressure_pa for c in table.channels])
        self._lag_s = np.array([c.lag_s for c in table.channels])
        self.pressure_pa = np.zeros(len(table.channels))
        self.command_pa = np.zeros(len(table.channels))
        self._blend_dt_s = None
        self._blend = None
        self._rest_for = None  # the pressures the cached rest angles belong to
        self._rest = None

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self._table.channels)

    def command(self, pressure_pa) -> None:
        """Set the commanded pressure of every channel (Pa), limited to [0, max]."""
        self.command_pa = np.clip(np.asarray(pressure_pa, dtype=float), 0.0, self.max_pressure_pa)

    def set_pressure(self, pressure_pa) -> None:
        """Set both the command and the actual pressure at once (no lag), e.g. for statics."""
        self.command(pressure_pa)
        self.pressure_pa = self.command_pa.copy()

    def advance(self, dt_s: float) -> None:
        """Move the actual pressures toward the command over ``dt_s`` seconds."""
        if self._blend_dt_s != dt_s:
            with np.errstate(divide="ignore"):
                self._blend = np.where(self._lag_s > 0, -np.expm1(-dt_s / self._lag_s), 1.0)
            self._blend_dt_s = dt_s
        gap = self.command_pa - self.pressure_pa
        if np.count_nonzero(gap):  # a tenth of np.any's cost on a few channels, every step
            # Snap once within a micropascal, so a settled channel stops changing the rest angles.
            self.pressure_pa = np.where(np.abs(gap) < 1e-6, self.command_pa,
                                        self.pressure_pa + self._blend * gap)

    def tip_angles_rad(self) -> np.ndarray:
        """Calibrated free tip bending angle of each channel at its present pressure."""
        return np.array([m.tip_angle_rad(float(pr)) for m, pr in zip(self._maps, self.pressure_pa)])

    def tip_angles_at_max_rad(self) -> np.ndarray:
        """Calibrated free tip bending angle of each channel at its maximum pressure."""
        return np.array([m.tip_angle_rad(pm) for m, pm in zip(self._maps, self.max_pressure_pa)])

    def rest_angles(self) -> np.ndarray:
        """Rest position of every soft DOF at the present pressures (rad, m for stretch).

        Cached: every change of pressure makes a new array, so the cache holds while the same
        array stands.
        """
        if self._rest_for is not self.pressure_pa:
            t = self._table
            self._rest = t.rest + t.bend_share * self.tip_angles_rad()[t.channel_of]
            self._rest_for = self.pressure_pa
        return self._rest
