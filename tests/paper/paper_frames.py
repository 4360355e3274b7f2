"""A self-prior fitted on real sticker-free frames, shared by the paper's continuous claims
(a helper module: a second ``conftest.py`` would replace ``tests/conftest.py`` in ``sys.modules``
for the test files that import from it).

A neural spline flow (``selfprior_mj.self_prior.SelfPrior``, the paper's NSF) is fitted, as
§3.2's self-prior objective fits it (maximum likelihood of observed frames), on 3,000 frames of
sticker-free motor babbling in ``sticker_reach``. Its input is small so that the fit takes a
few seconds: the touch pooled over 4 x 2 patches of 20 x 15 taxels, and the three joint
positions scaled to [-1, 1] (touch and proprioception together, the paper's multimodal
observation). The babbler is the ``cpu`` preset's (uniform, hand-height bias -0.3: the hand
often rests on the skin, so a touch by the hand is a familiar frame).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import dm_env
import numpy as np
import torch

from selfprior_mj import tasks
from selfprior_mj.babbling import UniformBabbling
from selfprior_mj.config import SelfPriorConfig
from selfprior_mj.self_prior import SelfPrior

BIAS = (0.0, 0.0, -0.3)


def frame_input(env: dm_env.Environment, time_step: dm_env.TimeStep) -> np.ndarray:
    """The flow's input for one frame: pooled touch, then scaled proprioception."""
    joints = env.physics.controlled_joints
    tactile = time_step.observation["tactile"]
    proprioception = time_step.observation["proprioception"]
    patches = tactile.reshape(4, 20, 2, 15).mean((1, 3)).ravel()
    scaled = 2 * (proprioception - joints.low) / (joints.high - joints.low) - 1
    return np.r_[patches, scaled].astype(np.float32)


def run_episode(
    env: dm_env.Environment, policy: Callable[[dm_env.TimeStep], np.ndarray]
) -> dict[str, np.ndarray]:
    """One episode: each frame's flow input and the task's evaluation-only facts about it."""
    time_step, rows = env.reset(), []
    while True:
        info = env.task.info(env.physics)
        rows.append((frame_input(env, time_step), info["sticker_attached"], info["hand_touching"]))
        if time_step.last():
            break
        time_step = env.step(policy(time_step))
    inputs, attached, touching = zip(*rows, strict=True)
    return {
        "input": np.stack(inputs),
        "attached": np.array(attached),
        "touching": np.array(touching),
    }


def babbling(seed: int, attach_step: int | None, steps: int) -> dict[str, np.ndarray]:
    """An episode of the ``cpu`` preset's babbling (seeded)."""
    env = tasks.load("sticker_reach", seed=seed, attach_step=attach_step, episode_length=steps)
    return run_episode(env, UniformBabbling(env.action_spec(), seed=seed, bias=BIAS))


@functools.cache
def frame_self_prior() -> SelfPrior:
    """The flow fitted on 3,000 sticker-free babbling frames (seed 0), once per process."""
    x = torch.as_tensor(babbling(0, None, 3000)["input"])
    torch.manual_seed(0)
    prior = SelfPrior(SelfPriorConfig(transforms=2, hidden=32), features=x.shape[1])
    optimiser = torch.optim.AdamW(prior.parameters(), lr=5e-3)
    prior.update_statistics(x)
    generator = torch.Generator().manual_seed(0)
    with torch.enable_grad():  # whatever the caller's mode
        for _ in range(150):
            batch = x[torch.randint(len(x), (256,), generator=generator)]
            loss, _ = prior.loss(batch, torch.ones(256))
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    return prior.eval()
