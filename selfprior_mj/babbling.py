r"""Motor babbling: random policies that act without any drive (§4.1, §4.2).

The paper's babbling "randomly selects its actions"; it does not say how. Two processes:

- :class:`UniformBabbling` draws each action uniformly from the action spec, independently at every
  step (white noise). With no bias it is the random baseline of every evaluation. A per-dimension
  ``bias`` shifts the draw (then clips): a negative bias on the hand-height action makes the hand
  rest on the skin under its own weight and lift now and then (bias -0.3: mean height ~3 mm,
  ~20% of frames a full-pressure touch, against 0.5% unbiased), wherever it is. ``rests``
  ``(p, shortest, longest)`` lets the babbler pause: after each move it starts, with probability
  ``p``, a rest of a uniformly drawn ``shortest..longest`` steps in which every action is 0 and
  the arm keeps its pose, as infants' spontaneous movements alternate with stillness (a
  fraction ``p L / (1 + p L)`` of steps still, ``L`` the mean rest).
- :class:`SmoothBabbling` draws temporally correlated actions (an Ornstein-Uhlenbeck process,
  clipped to the spec), as infants' spontaneous movements are: a movement persists for tens of
  steps, so the hand sweeps across the skin and rests on it instead of jittering in place. It
  looks at nothing, least of all at the sticker.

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

__all__ = ["SmoothBabbling", "UniformBabbling", "training_babbler"]


def training_babbler(
    training: TrainingConfig, action_spec: specs.BoundedArray, seed: int | None
) -> UniformBabbling | SmoothBabbling:
    """The babbler of ``training`` (``babbling``, ``babbling_bias``, ``babbling_rests``).

    >>> from selfprior_mj import tasks
    >>> from selfprior_mj.config import cpu
    >>> env = tasks.load("sticker_reach", seed=0)
    >>> type(training_babbler(cpu().training, env.action_spec(), seed=0)).__name__
    'UniformBabbling'
    """
    if training.babbling == "smooth":
        return SmoothBabbling(action_spec, seed)
    return UniformBabbling(
        action_spec,
        seed,
        tuple(training.babbling_bias) or None,
        tuple(training.babbling_rests) or None,
    )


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
        rests: tuple[float, int, int] | None = None,
    ) -> None:
        self._spec = action_spec
        self._rng = np.random.default_rng(seed)
        self._bias = np.zeros(action_spec.shape) if bias is None else np.asarray(bias, float)
        if self._bias.shape != tuple(action_spec.shape):
            raise ValueError(
                f"babbling bias needs one value per action dimension {action_spec.shape}, "
                f"got {self._bias.shape}"
            )
        if rests is not None:
            p, shortest, longest = rests
            if not (0.0 <= p <= 1.0 and 1 <= int(shortest) <= int(longest)):
                raise ValueError(
                    "babbling rests are (probability in [0, 1], shortest >= 1, longest >= "
                    f"shortest) steps, got {tuple(rests)!r}"
                )
        self._rests = None if rests is None else (float(rests[0]), int(rests[1]), int(rests[2]))
        self._resting = 0

    def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
        """The next action (the time step is ignored: babbling does not look)."""
        spec = self._spec
        if self._resting > 0:
            self._resting -= 1
            return np.zeros(spec.shape, spec.dtype)
        action = self._rng.uniform(spec.minimum, spec.maximum, spec.shape) + self._bias
        if self._rests is not None and self._rng.random() < self._rests[0]:
            self._resting = int(self._rng.integers(self._rests[1], self._rests[2] + 1))
        return np.clip(action, spec.minimum, spec.maximum).astype(spec.dtype)


class SmoothBabbling:
    r"""Temporally correlated babbling: :math:`a_t = \rho a_{t-1} + \sigma \sqrt{1 - \rho^2}\,
    \xi_t`, :math:`\xi_t \sim N(0, 1)`, clipped to the spec.

    Arguments:
        action_spec: The environment's ``BoundedArray`` action spec.
        seed: Seed of the policy's own random stream.
        correlation: :math:`\rho`, the step-to-step correlation (0.95: ~20-step movements).
        scale: :math:`\sigma`, the stationary standard deviation of the actions.
    """

    def __init__(
        self,
        action_spec: specs.BoundedArray,
        seed: int | None = None,
        correlation: float = 0.95,
        scale: float = 0.7,
    ) -> None:
        if not 0 <= correlation < 1:
            raise ValueError(f"correlation must lie in [0, 1), got {correlation}")
        self._spec = action_spec
        self._rng = np.random.default_rng(seed)
        self.correlation, self.scale = correlation, scale
        self._state = self._rng.normal(0.0, scale, action_spec.shape)

    def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
        """The next action (the time step is ignored: babbling does not look)."""
        if time_step.first():
            self._state = self._rng.normal(0.0, self.scale, self._spec.shape)
        noise = self._rng.normal(0.0, 1.0, self._spec.shape)
        rho = self.correlation
        self._state = rho * self._state + self.scale * np.sqrt(1 - rho * rho) * noise
        return np.clip(self._state, self._spec.minimum, self._spec.maximum).astype(
            self._spec.dtype
        )
