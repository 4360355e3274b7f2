"""Training: the agent and its update, replay, the headless loop, and checkpoints."""

from selfprior_mj.training.agent import NonFiniteLoss, SelfPriorAgent
from selfprior_mj.training.checkpoint import CheckpointError, read_checkpoint
from selfprior_mj.training.loop import StageClock, extend, load_checkpoint, train
from selfprior_mj.training.replay import Episode, Replay

__all__ = [
    "CheckpointError",
    "Episode",
    "NonFiniteLoss",
    "Replay",
    "SelfPriorAgent",
    "StageClock",
    "extend",
    "load_checkpoint",
    "read_checkpoint",
    "train",
]
