r"""Where a run's babbling hand rests: the check a body's babbling bias must pass.

The self-prior learns the frames the babbler shows it (§4.2). The paper's body rests its hand
on the skin under a downward bias on its height joint, so a pressed touch is familiar and a
sticker under the hand is covered; a body whose hand height comes from several joints must
get the same from the joints that lower its hand (``training.babbling_bias``,
``docs/bodies.md``, step 8). :func:`where_the_hand_rests` measures it from babbling alone,
before any training: over the skin, how high the hand centre is above it, how often it lies on
it and how often it presses within the tactile range. On a body with several hands every hand
counts, each over the skin under it (``InfantPhysics.skin_under``); ``by_patch`` says over
which patch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from selfprior_mj import tasks
from selfprior_mj.babbling import training_babbler
from selfprior_mj.config import TrainingConfig

__all__ = ["HandRest", "where_the_hand_rests"]

ON_THE_SKIN = 1e-5  # m: a hand centre this close above the skin lies on it


@dataclass(frozen=True)
class HandRest:
    """The babbling hands' height over the skin, pooled over episodes and hands.

    Arguments:
        frames: Hand-steps with the hand centre over the skin under it (in-plane).
        steps: Hand-steps in all (steps times hands).
        height_percentiles: The hand centre's height above the skin at the 5th, 25th, 50th,
            75th and 95th percentile of those frames (metres).
        on_the_skin: Fraction of those frames with the hand on the skin
            (height <= :data:`ON_THE_SKIN`).
        touching: Fraction of those frames with the hand within the tactile range (it presses
            taxels).
        by_patch: Of those frames, the fraction over each patch.
    """

    frames: int
    steps: int
    height_percentiles: tuple[float, ...]
    on_the_skin: float
    touching: float
    by_patch: dict[str, float] | None = None

    @property
    def touching_steps(self) -> float:
        """Fraction of all hand-steps with the hand pressing the skin under it."""
        return self.touching * self.frames / self.steps if self.frames else 0.0

    def describe(self) -> str:
        """One line, heights in millimetres."""
        mm = ", ".join(f"{1000 * h:.1f}" for h in self.height_percentiles)
        line = (
            f"over the skin {self.frames}/{self.steps} steps; hand height (mm, 5/25/50/75/95th "
            f"percentile) {mm}; on the skin {self.on_the_skin:.1%}; touching {self.touching:.1%}"
        )
        if self.by_patch and len(self.by_patch) > 1:
            line += "; over " + ", ".join(f"{k} {v:.0%}" for k, v in self.by_patch.items())
        return line


def where_the_hand_rests(
    training: TrainingConfig, seeds: Sequence[int], episode_length: int = 500
) -> HandRest:
    """Babbles one episode of ``training.task`` per seed with ``training``'s babbler (the
    task and the babbler seeded by the seed) and pools where the hands are over the skin.

    >>> from selfprior_mj.config import cpu
    >>> rest = where_the_hand_rests(cpu().training, seeds=[0], episode_length=200)
    >>> rest.steps, 0 < rest.frames <= rest.steps, 0 <= rest.touching <= 1
    (200, True, True)
    """
    if not seeds:
        raise ValueError("where_the_hand_rests needs at least one seed")
    heights, ranges, patches, steps = [], [], [], 0
    for seed in seeds:
        env = tasks.load(training.task, seed=seed, episode_length=episode_length)
        babble = training_babbler(training, env.action_spec(), seed)
        time_step = env.reset()
        while not time_step.last():
            time_step = env.step(babble(time_step))
            for patch, (u, v, w) in env.physics.hands_on_skin():
                steps += 1
                if patch.grid.contains(u, v):
                    heights.append(w)
                    ranges.append(patch.grid.touch_range)
                    patches.append(patch.name)
    heights = np.asarray(heights)
    if heights.size == 0:
        return HandRest(0, steps, (float("nan"),) * 5, float("nan"), float("nan"), {})
    names = [patch.name for patch in env.physics.patches]
    return HandRest(
        frames=int(heights.size),
        steps=steps,
        height_percentiles=tuple(float(h) for h in np.percentile(heights, [5, 25, 50, 75, 95])),
        on_the_skin=float(np.mean(heights <= ON_THE_SKIN)),
        touching=float(np.mean(heights < np.asarray(ranges))),
        by_patch={name: patches.count(name) / len(patches) for name in names},
    )
