r"""Motor babbling: random policies that act without any drive (§4.1, §4.2).

The paper's babbling "randomly selects its actions"; it does not say how.
:class:`UniformBabbling` draws each action uniformly from the action spec, independently at every
step (white noise). With no bias it is the random baseline of every evaluation. A per-dimension
``bias`` shifts the draw (then clips): a negative bias on the hand-height action makes the hand
rest on the skin under its own weight and lift now and then, wherever it is; it never looks at
the sticker.

:func:`training_babbler` builds the babbler a run's config names: the same process drives the
training's babbling episodes and the evaluation's *training babbler* baseline.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import dm_env
import numpy as np
from dm_env import specs

if TYPE_CHECKING:
    from selfprior_mj.config import TrainingConfig

__all__ = ["UniformBabbling", "training_babbler"]


def training_babbler(
    training: TrainingConfig, action_spec: specs.BoundedArray, seed: int | None
) -> UniformBabbling:
    """The babbler of ``training`` (``babbling_bias``).

    >>> from selfprior_mj import tasks
    >>> from selfprior_mj.config import cpu
    >>> env = tasks.load("sticker_reach", seed=0)
    >>> type(training_babbler(cpu().training, env.action_spec(), seed=0)).__name__
    'UniformBabbling'
    """
    return UniformBabbling(action_spec, seed, tuple(training.babbling_bias) or None)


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

    def __init__(
        self,
        action_spec: specs.BoundedArray,
        seed: int | None = None,
        bias: tuple[float, ...] | np.ndarray | None = None,
    ) -> None:
        self._spec = action_spec
        self._rng = np.random.default_rng(seed)
        self._bias = np.zeros(action_spec.shape) if bias is None else np.asarray(bias, float)
        if self._bias.shape != tuple(action_spec.shape):
            raise ValueError(
                f"babbling bias needs one value per action dimension {action_spec.shape}, "
                f"got {self._bias.shape}"
            )

    def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
        """The next action (the time step is ignored: babbling does not look)."""
        spec = self._spec
        action = self._rng.uniform(spec.minimum, spec.maximum, spec.shape) + self._bias
        return np.clip(action, spec.minimum, spec.maximum).astype(spec.dtype)
