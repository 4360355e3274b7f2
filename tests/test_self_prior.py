"""The self-prior (selfprior_mj.self_prior, Eq. 14, §4.2): a flow that fits a density, the 5%
share of sticker frames in its data, the modalities it sees, and the
babbling-only variant of its data."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import debug_agent, tiny_batch

from selfprior_mj.config import SelfPriorConfig, apply_overrides, debug
from selfprior_mj.self_prior import SelfPrior
from selfprior_mj.training import SelfPriorAgent

# -- the density -------------------------------------------------------------------------------


def test_the_self_prior_fits_a_toy_density() -> None:
    """Two Gaussian blobs in 2-D: after fitting, points of the blobs are far likelier than points
    between them, and the log-likelihood is near the true entropy bound."""
    torch.manual_seed(0)
    prior = SelfPrior(SelfPriorConfig(transforms=3, hidden=32, lr=5e-3), features=2)
    optimiser = torch.optim.AdamW(prior.parameters(), lr=5e-3)
    centres = torch.tensor([[-2.0, 0.0], [2.0, 0.0]])

    def sample(n: int) -> torch.Tensor:
        return centres[torch.randint(2, (n,))] + 0.3 * torch.randn(n, 2)

    prior.update_statistics(sample(4096))
    for _ in range(250):
        loss, _ = prior.loss(sample(256), torch.ones(256))
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    with torch.no_grad():
        on_blob = prior.log_prob(centres)
        between = prior.log_prob(torch.tensor([[0.0, 0.0], [0.0, 2.0]]))
        nll = -prior.log_prob(sample(4096)).mean()
    assert on_blob.min() > between.max() + 3.0
    # The data's entropy in the flow's standardised space is about 1.63 nats (two blobs of
    # std 0.15 at +-0.99 along x, unit std along y): the fit must come close to it.
    assert nll < 1.9


# -- its data ----------------------------------------------------------------------------------


def test_sticker_frames_are_weighted_to_the_configured_fraction() -> None:
    agent = debug_agent()
    sticker = torch.tensor([[1.0] * 4, [0.0] * 4, [0.0] * 4, [1.0] * 4])
    w = agent._sticker_weights(sticker)
    share = (w * sticker).sum() / w.sum()
    assert share == pytest.approx(agent.config.self_prior.sticker_fraction)


@pytest.mark.parametrize("episodes", ["all", "random"])
def test_a_babbling_only_self_prior_never_learns_from_policy_episodes(episodes) -> None:
    """``self_prior.episodes = "random"`` (the authors' later code): the flow's parameters move
    only when the batch holds babbling sequences."""
    agent = debug_agent(apply_overrides(debug(), [f"self_prior.episodes={episodes}"]))
    batch = {
        "tactile": np.random.default_rng(0).random((2, 6, 80, 30), np.float32),
        "proprioception": np.zeros((2, 6, 3), np.float32),
        "prev_action": np.zeros((2, 6, 3), np.float32),
        "is_first": np.eye(6, dtype=bool)[[0, 0]],
        "sticker": np.array([True, False]),
        "random": np.array([False, False]),
    }
    before = [p.detach().clone() for p in agent.self_prior.parameters()]
    agent.update(batch, np.random.default_rng(0), behaviour=False)
    moved = any(
        not torch.equal(a, b) for a, b in zip(before, agent.self_prior.parameters(), strict=True)
    )
    assert moved == (episodes == "all")
    batch["random"] = np.array([True, False])
    agent.update(batch, np.random.default_rng(0), behaviour=False)
    assert any(
        not torch.equal(a, b) for a, b in zip(before, agent.self_prior.parameters(), strict=True)
    )


# -- what it sees ------------------------------------------------------------------------------


def _assert_one_update_scores_the_self_prior(agent: SelfPriorAgent) -> None:
    """One update on a tiny batch (a sticker and a clean babbling sequence) gives finite
    self-prior loss and EFE term."""
    metrics = agent.update(tiny_batch(), np.random.default_rng(0))
    assert math.isfinite(metrics["loss/self_prior"]) and math.isfinite(metrics["efe/self_prior"])


@pytest.mark.parametrize("modalities", ["touch+proprioception", "touch", "proprioception"])
def test_the_self_prior_sees_only_the_modalities_it_is_given(modalities) -> None:
    """Touch-only (the ablation of §4.2) must not depend on where the decoded hand is, nor
    proprioception-only on the decoded touch; the multimodal default is the embedding itself.
    (A tactile decoder given the decoded pose, ``encoder.tactile_given_pose``, makes the decoded
    touch depend on the pose by design, so it is off here.)"""
    config = apply_overrides(
        debug(), [f"self_prior.modalities={modalities}", "encoder.tactile_given_pose=false"]
    )
    agent = debug_agent(config)
    wm = agent.world_model
    state = agent.initial_state(4)
    state = wm.rssm.prior(state, torch.zeros(4, agent.n_actions))
    with torch.no_grad():
        before = wm.self_prior_input(state, modalities)
        for p in wm.decoder.proprioception.parameters():
            p.add_(1.0)
        after_proprio = wm.self_prior_input(state, modalities)
        for p in wm.decoder.tactile.parameters():
            p.add_(1.0)
        after_touch = wm.self_prior_input(state, modalities)
    assert before.shape == (4, config.encoder.embedding)
    if modalities == "touch+proprioception":
        assert torch.equal(before, wm.rssm.predicted_embedding(state))
    assert torch.equal(before, after_proprio) == (modalities != "proprioception")
    assert torch.equal(after_proprio, after_touch) == (modalities != "touch")
    _assert_one_update_scores_the_self_prior(agent)
