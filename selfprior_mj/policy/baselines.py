"""The controls of every evaluation: unbiased random actions and a run's own training babbler.

Both are ``make_policy(env, k)`` factories, seeded by the evaluation seed ``k`` so that a rerun
meets the same actions.
"""

from __future__ import annotations

from collections.abc import Callable

import dm_env
import numpy as np

from selfprior_mj.babbling import UniformBabbling, training_babbler
from selfprior_mj.config import TrainingConfig
from selfprior_mj.seeds import evaluation_env_seed

__all__ = ["babbler_policy", "random_policy"]


def random_policy(env: dm_env.Environment, k: int) -> Callable[[dm_env.TimeStep], np.ndarray]:
    """``make_policy`` for the random baseline: unbiased uniform babbling."""
    return UniformBabbling(env.action_spec(), seed=evaluation_env_seed(k))


def babbler_policy(training: TrainingConfig):
    """``make_policy`` for the training babbler baseline: the babbling of a run's ``training``
    config (:func:`~selfprior_mj.babbling.training_babbler`), seeded by the evaluation seed.
    The ``cpu`` preset's babbler rests the hand on the skin, so it touches a sticker far more
    often than unbiased random actions: the fair control for an agent trained beside it."""

    def make(env: dm_env.Environment, k: int) -> Callable[[dm_env.TimeStep], np.ndarray]:
        return training_babbler(training, env.action_spec(), evaluation_env_seed(k))

    return make
