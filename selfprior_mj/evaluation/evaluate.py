r"""Trained agents as policies of the task, and the reaching protocol of issue 4 / Fig. 8.

An evaluation episode has no sticker for its first ``attach_step`` steps; then the caregiver
attaches one at a random place. It *reaches* when the hand-sticker 3-D distance first drops to
the reach distance (10 mm) within ``reach_window`` steps of attachment, and *removes* it when
the task removes it (10 consecutive steps in reach) in that window. Env seeds of evaluation are
never those of training (training uses ``seed * 1000 + i``; evaluation ``10**6 + k``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import dm_env
import numpy as np
import torch

from selfprior_mj import tasks
from selfprior_mj.babbling import UniformBabbling
from selfprior_mj.training.agent import SelfPriorAgent
from selfprior_mj.world_model import LatentState

__all__ = ["Agent", "evaluate_policy", "load_agent"]

EVAL_SEED_BASE = 10**6


class Agent:
    """A trained agent acting in a dm_env task: ``reset()``, ``act(time_step) -> action``.

    After each ``act``, ``expected_free_energy`` holds the EFE terms (and ``total``) of the
    agent's current state, as it would score it in imagination (``track_efe=False`` skips this
    for speed: the self-prior is most of the cost of a step).
    """

    def __init__(
        self, model: SelfPriorAgent, deterministic: bool = True, track_efe: bool = True
    ) -> None:
        self.model = model.eval()
        self.deterministic = deterministic
        self.track_efe = track_efe
        self.expected_free_energy: dict[str, float] = {}
        self.reset()

    def reset(self) -> None:
        self._device = self.model.proprio_low.device
        self._state: LatentState = self.model.initial_state(1)
        self._prev_action = torch.zeros(1, self.model.n_actions, device=self._device)

    def act(self, time_step: dm_env.TimeStep) -> np.ndarray:
        if time_step.first():
            self.reset()
        observation = time_step.observation
        tactile = torch.as_tensor(observation["tactile"], device=self._device)[None]
        proprio = torch.as_tensor(observation["proprioception"], device=self._device)[None]
        first = torch.tensor([time_step.first()], device=self._device)
        action, self._state = self.model.step(
            self._state, self._prev_action, tactile, proprio, first, self.deterministic
        )
        if self.track_efe:
            with torch.no_grad():
                total, terms = self.model.efe(self._state)
            self.expected_free_energy = {"total": float(total[0])} | {
                name: float(value[0]) for name, value in terms.items()
            }
        self._prev_action = action
        return action[0].cpu().numpy().astype(np.float64)


def load_agent(path: str | Path, deterministic: bool = True) -> Agent:
    """Loads a trained agent from a run directory (or its ``checkpoint.pt``)."""
    from selfprior_mj.training.loop import load_checkpoint

    path = Path(path)
    run_dir = path.parent if path.is_file() else path
    _, model, _ = load_checkpoint(run_dir)
    return Agent(model, deterministic)


def evaluate_policy(
    make_policy: Callable[[dm_env.Environment, int], Callable[[dm_env.TimeStep], np.ndarray]],
    task: str = "sticker_reach",
    seeds: list[int] | range = range(16),
    attach_step: int = 100,
    episode_length: int = 500,
    reach_window: int = 400,
) -> dict:
    """Runs one evaluation episode per seed; returns per-episode records and rates."""
    records = []
    for k in seeds:
        env = tasks.load(
            task, seed=EVAL_SEED_BASE + k, attach_step=attach_step, episode_length=episode_length
        )
        policy = make_policy(env, k)
        time_step = env.reset()
        reached_at = removed_at = None
        on_grid = 0
        while not time_step.last():
            was_on = env.task.sticker_attached
            time_step = env.step(policy(time_step))
            t = env.task.time
            on_grid += env.task.info(env.physics)["hand_on_grid"]
            since = t - attach_step
            distance = env.task.hand_to_sticker_distance(env.physics)
            in_window = 0 < since <= reach_window
            if (
                in_window
                and reached_at is None
                and (
                    (not math.isnan(distance) and distance <= env.task.reach_distance(env.physics))
                    or (was_on and not env.task.sticker_attached)
                )
            ):
                reached_at = since
            if in_window and was_on and not env.task.sticker_attached and removed_at is None:
                removed_at = since
        records.append(
            {
                "seed": k,
                "reached_at": reached_at,
                "removed_at": removed_at,
                "on_grid": on_grid / episode_length,
            }
        )
    n = len(records)
    return {
        "episodes": records,
        "reach_rate": sum(r["reached_at"] is not None for r in records) / n,
        "removal_rate": sum(r["removed_at"] is not None for r in records) / n,
        "on_grid": float(np.mean([r["on_grid"] for r in records])),
    }


def agent_policy(model: SelfPriorAgent, deterministic: bool = True):
    """``make_policy`` for :func:`evaluate_policy` from a trained model."""

    def make(env: dm_env.Environment, k: int) -> Callable[[dm_env.TimeStep], np.ndarray]:
        return Agent(model, deterministic, track_efe=False).act

    return make


def random_policy(env: dm_env.Environment, k: int) -> Callable[[dm_env.TimeStep], np.ndarray]:
    """``make_policy`` for the random baseline: unbiased uniform babbling."""
    return UniformBabbling(env.action_spec(), seed=EVAL_SEED_BASE + k)
