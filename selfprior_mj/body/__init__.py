"""The body: MJCF infant bodies read through named accessors, and their tactile skin (one or
more patches)."""

from selfprior_mj.body.physics import ControlledJoints, InfantPhysics
from selfprior_mj.body.tactile import Patch, TactileGrid

__all__ = ["ControlledJoints", "InfantPhysics", "Patch", "TactileGrid"]
