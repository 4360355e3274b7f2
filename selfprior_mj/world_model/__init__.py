"""The world model: a recurrent state-space model (RSSM) trained by variational free energy."""

from selfprior_mj.world_model.rssm import RSSM, LatentState, WorldModel

__all__ = ["RSSM", "LatentState", "WorldModel"]
