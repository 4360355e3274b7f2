r"""Motor babbling: random policies that act without any drive (§4.1, §4.2).

The paper's babbling "randomly selects its actions"; it does not say how. :class:`UniformBabbling`
draws each action uniformly from the action spec, independently at every step (white noise).
It is also the random baseline of every evaluation.
"""

from __future__ import annotations

import dm_env
import numpy as np
from dm_env import specs

__all__ = ["UniformBabbling"]


class UniformBabbling:
    """Actions drawn i.i.d. uniformly from a bounded action spec.

    Arguments:
        action_spec: The environment's ``BoundedArray`` action spec.
        seed: Seed of the policy's own random stream (independent of the environment's).

    Example:
        >>> from selfprior_mj import tasks
        >>> env = tasks.load("sticker_reach", seed=0)
        >>> policy = UniformBabbling(env.action_spec(), seed=0)
        >>> policy(env.reset()).shape
        (3,)
    """

    def __init__(self, action_spec: specs.BoundedArray, seed: int | None = None) -> None:
        self._spec = action_spec
        self._rng = np.random.default_rng(seed)

    def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
        """The next action (the time step is ignored: babbling does not look)."""
        return self._rng.uniform(self._spec.minimum, self._spec.maximum, self._spec.shape).astype(
            self._spec.dtype
        )
