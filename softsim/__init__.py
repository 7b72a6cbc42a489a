"""softsim: a batch simulator for a 6-DOF arm carrying a soft pneumatic gripper."""

from softsim.quiet_output import quiet_pybullet_import

__version__ = "0.1.0"

quiet_pybullet_import()  # no "pybullet build time" banner on every command's stderr
