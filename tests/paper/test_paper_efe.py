"""The paper's Fig. 8b (§4.2): the expected free energy of the agent's state rises when a
sticker appears, falls as the hand reaches it and is lowest once it is removed.

The expected free energy is ``selfprior_mj.efe.ExpectedFreeEnergy`` with the paper's weights
(§2's EFE with the self-prior, ``eq:efe_with_self_prior``, with only its self-prior term, as
in §4.2), on the self-prior fitted to sticker-free babbling of ``paper_frames.py``. The world
model is taken to be accurate, the assumption §4.2 states for its continuous model ("to ensure
the acquisition of an accurate world model, similar to the assumption in the discrete
environment that A and B were already known"): the state's embedded observation is the frame's
own input to the flow. (With this repository's RSSM instead, the sticker barely moved the EFE
in a trial made for this test: the mean EFE over the frames with the sticker on, against the
same episodes with an unfelt phantom sticker, differed by -0.4 to +2.5 nats at the initial
weights and by -0.7 to +4.5 nats after training a debug-preset agent for 16 episodes and 600
world-model updates, about 95 s of one core. Fig. 8b needs a world model that draws the
sticker, which the ``cpu`` preset takes an hour to train.)

The hand is a scripted reacher that reads the true state: still until the sticker is on, then
each step the action of {-1, 0, 1}^3 that brings it closest to the sticker, so that the frame
just before the sticker appears and the first one with it differ by the sticker only.

The discrete experiment's claims (Fig. 5, and the habituation of Fig. 6) are stated in
``tests/test_discrete.py::test_protocol_outcomes_match_the_paper``; the body's numbers (§4.2's
link lengths, joint ranges, steps, radii, tactile grid, reach and removal rules) in
``tests/test_body.py``, ``tests/test_tactile.py`` and ``tests/test_task.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import greedy_towards_sticker
from paper_frames import frame_self_prior, run_episode

from selfprior_mj import tasks
from selfprior_mj.config import EFEConfig
from selfprior_mj.efe import ExpectedFreeEnergy
from selfprior_mj.world_model import LatentState

ATTACH, LENGTH, SEEDS = 20, 100, range(6)


class _AccurateWorldModel:
    """A world model whose belief is the observation: the state's ``h`` holds the frame's
    input to the flow, and that is its embedded observation."""

    class rssm:  # the attribute ExpectedFreeEnergy reads
        @staticmethod
        def predicted_embedding(state: LatentState) -> torch.Tensor:
            return state.h

    @staticmethod
    def self_prior_input(state: LatentState, modalities: str):
        assert modalities == "touch+proprioception"
        return state.h


def _reacher(env):
    return lambda time_step: greedy_towards_sticker(env)


@pytest.fixture(scope="module")
def reaches() -> list[dict[str, np.ndarray]]:
    """Six evaluation-like episodes (sticker on at step 20, 100 steps), each with the EFE of
    every frame's state."""
    efe = ExpectedFreeEnergy(EFEConfig(), _AccurateWorldModel(), frame_self_prior())
    episodes = []
    for seed in SEEDS:
        env = tasks.load(
            "sticker_reach", seed=1000 + seed, attach_step=ATTACH, episode_length=LENGTH
        )
        episode = run_episode(env, _reacher(env))
        x = torch.as_tensor(episode["input"])
        state = LatentState(
            x, torch.zeros(len(x), 1), torch.zeros(len(x), 1), torch.ones(len(x), 1)
        )
        with torch.no_grad():
            total, terms = efe(state)
        torch.testing.assert_close(total, terms["self_prior"])
        episode["efe"] = total.numpy()
        episodes.append(episode)
    return episodes


def test_the_expected_free_energy_rises_when_a_sticker_appears(reaches) -> None:
    """Fig. 8b, and §4.1 for the same mechanism: a sticker is "a low-probability situation"
    under the self-prior, "resulting in an increase in free energy". The hand has not moved
    between the two frames compared; only the sticker is new."""
    for episode in reaches:
        attached = np.flatnonzero(episode["attached"])
        assert attached[0] == ATTACH
        pose = episode["input"][:, -3:]
        np.testing.assert_array_equal(pose[ATTACH], pose[ATTACH - 1])
        assert episode["efe"][ATTACH] > episode["efe"][ATTACH - 1] + 3.0


def test_reaching_the_sticker_lowers_the_expected_free_energy_and_removing_it_most(
    reaches,
) -> None:
    """Fig. 8b's caption: "Reaching for the sticker reduces expected free energy, and removing
    the sticker leads to its minimization" (§4.2: "touching the sticker aligned with the
    self-prior, minimizing free energy"). As in Fig. 8b, the means over episodes: the last
    frames before removal (the hand on the sticker) cost less than the first frame with the
    sticker, and the frames after removal less than those while it was on."""
    first, on_it, attached, after = [], [], [], []
    for episode in reaches:
        efe, on = episode["efe"], np.flatnonzero(episode["attached"])
        assert on[-1] + 1 < LENGTH, "the scripted reacher removes every sticker"
        first.append(efe[on[0]])
        on_it.append(efe[on[-3:]].mean())
        attached.append(efe[on].mean())
        after.append(efe[on[-1] + 1 :].mean())
    assert np.mean(on_it) < np.mean(first) - 5.0
    assert np.mean(after) < np.mean(attached) - 5.0
