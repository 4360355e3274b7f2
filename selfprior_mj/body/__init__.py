"""The body: MJCF infant bodies read through named accessors, and their tactile skin."""

from selfprior_mj.body.physics import ControlledJoints, InfantPhysics
from selfprior_mj.body.tactile import TactileGrid

__all__ = ["ControlledJoints", "InfantPhysics", "TactileGrid"]
