r"""What the self-prior prefers, by frame type (evaluation only).

The agent filters babbling episodes (its own policy is not used); every frame is scored by the
self-prior on the embedded observation of its posterior state, :math:`\log \tilde p(\hat o_t)`
— the density the agent plans with — and sorted by what the evaluation-only state of the task
says it shows:

- ``clean/no_touch``, ``clean/touch``: no sticker; the hand off the skin or touching it.
- ``sticker/no_touch``: the sticker alone on the skin (the hand away or raised).
- ``sticker/touch_elsewhere``: sticker and hand touch both visible.
- ``sticker/covering``: the hand within reach of the sticker (3-D distance <= 10 mm), the sticker
  still showing.
- ``sticker/hidden``: the hand hides the sticker: the frame is exactly the one the skin would give
  without it (a full-pressure touch over it).

For reaching to emerge, ``sticker/hidden`` (and ``sticker/covering``) must be more familiar than
``sticker/no_touch`` and ``sticker/touch_elsewhere``. None of this reaches training.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from selfprior_mj import tasks
from selfprior_mj.babbling import UniformBabbling
from selfprior_mj.evaluation.evaluate import EVAL_SEED_BASE
from selfprior_mj.training.agent import SelfPriorAgent

__all__ = ["FRAME_TYPES", "self_prior_by_frame_type"]

FRAME_TYPES = (
    "clean/no_touch",
    "clean/touch",
    "sticker/no_touch",
    "sticker/touch_elsewhere",
    "sticker/covering",
    "sticker/hidden",
)


def _frame_type(env) -> str:
    task, physics = env.task, env.physics
    u, v, height = physics.hand_position()
    grid = physics.tactile_grid
    hand_touch = height < grid.touch_range and grid.contains(u, v)
    if not task.sticker_attached:
        return "clean/touch" if hand_touch else "clean/no_touch"
    if np.array_equal(physics.tactile(sticker_on=True), physics.tactile(sticker_on=False)):
        return "sticker/hidden"
    distance = task.hand_to_sticker_distance(physics)
    if not math.isnan(distance) and distance <= task.reach_distance(physics):
        return "sticker/covering"
    return "sticker/touch_elsewhere" if hand_touch else "sticker/no_touch"


@torch.no_grad()
def self_prior_by_frame_type(
    model: SelfPriorAgent,
    task: str = "sticker_reach",
    seeds: range | list[int] = range(8),
    episode_length: int = 500,
    attach_step: int = 100,
    babbling_bias: tuple[float, ...] | None = None,
) -> dict[str, dict[str, float]]:
    """Mean (and count) of :math:`\\log \\tilde p(\\hat o_t)` per frame type over babbling
    episodes with a sticker attached at ``attach_step``."""
    model.eval()
    scores: dict[str, list[float]] = {name: [] for name in FRAME_TYPES}
    device = model.proprio_low.device
    for k in seeds:
        env = tasks.load(
            task, seed=EVAL_SEED_BASE + k, attach_step=attach_step, episode_length=episode_length
        )
        babble = UniformBabbling(env.action_spec(), EVAL_SEED_BASE + k, babbling_bias or None)
        time_step = env.reset()
        state = model.initial_state(1)
        prev_action = torch.zeros(1, model.n_actions, device=device)
        while True:
            obs = time_step.observation
            tactile = torch.as_tensor(obs["tactile"], device=device)[None]
            proprio = torch.as_tensor(obs["proprioception"], device=device)[None]
            first = torch.tensor([time_step.first()], device=device)
            _, state = model.step(state, prev_action, tactile, proprio, first, deterministic=True)
            embedded = model.world_model.self_prior_input(
                state, model.config.self_prior.modalities
            )
            log_prob = float(model.self_prior.log_prob(embedded)[0])
            scores[_frame_type(env)].append(log_prob)
            if time_step.last():
                break
            action = babble(time_step)
            prev_action = torch.as_tensor(action, dtype=torch.float32, device=device)[None]
            time_step = env.step(action)
    return {
        name: {"log_prob": float(np.mean(v)) if v else float("nan"), "frames": len(v)}
        for name, v in scores.items()
    }
