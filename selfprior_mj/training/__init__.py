"""Training: the agent and its update, replay, and the headless loop with checkpoints."""

from selfprior_mj.training.agent import NonFiniteLoss, SelfPriorAgent
from selfprior_mj.training.loop import extend, load_checkpoint, train
from selfprior_mj.training.replay import Episode, Replay

__all__ = [
    "Episode",
    "NonFiniteLoss",
    "Replay",
    "SelfPriorAgent",
    "extend",
    "load_checkpoint",
    "train",
]
