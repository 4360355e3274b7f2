"""The world model: a recurrent state-space model (RSSM) trained by variational free energy, and
imagination with it."""

from selfprior_mj.world_model.imagination import Imagination, imagine, open_loop
from selfprior_mj.world_model.rssm import RSSM, LatentState, WorldModel

__all__ = ["RSSM", "Imagination", "LatentState", "WorldModel", "imagine", "open_loop"]
