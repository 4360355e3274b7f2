"""Expected free energy of imagined states (selfprior_mj.efe, Eq. 6 with the self-prior split
out): the signs of the self-prior and information-gain terms, a user's fixed preferred prior
as the extrinsic term, and a learned cost (the privileged one, pipeline validation only, or any
other plugged in the same way) as one more named term."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import ToyCost, debug_agent, tiny_batch

from selfprior_mj import tasks
from selfprior_mj.config import apply_overrides, debug
from selfprior_mj.efe import ExpectedFreeEnergy, PrivilegedDistance
from selfprior_mj.training import SelfPriorAgent, train

ENV = tasks.load("sticker_reach")


def test_efe_signs_familiar_observations_cost_less() -> None:
    """The self-prior term is -log p: a state whose embedded observation the flow finds likely
    has lower EFE; information gain enters with a minus sign (novelty lowers EFE)."""
    config = apply_overrides(debug(), ["efe.information_gain=1.0"])
    agent = debug_agent(config)
    rssm = agent.world_model.rssm
    state = rssm.prior(rssm.initial(64), torch.zeros(64, 3))
    embedded = rssm.predicted_embedding(state).detach()
    agent.self_prior.update_statistics(embedded)
    total, terms = agent.efe(state)
    log_p = agent.self_prior.log_prob(embedded)
    torch.testing.assert_close(terms["self_prior"], -log_p)
    assert (terms["information_gain"] <= 0).all()
    torch.testing.assert_close(total, terms["self_prior"] + terms["information_gain"])
    with pytest.raises(ValueError, match="preferred_prior"):
        debug_agent(apply_overrides(debug(), ["efe.extrinsic=1.0"]))


class _PreferArmStraight:
    """A fixed preferred prior: a Gaussian over normalised proprioception at (-1, -1, -1)."""

    def log_prob(
        self, skin: dict[str, torch.Tensor], proprioception: torch.Tensor
    ) -> torch.Tensor:
        return -0.5 * (proprioception + 1.0).square().sum(-1)


def test_a_user_preferred_prior_enters_efe_as_the_extrinsic_term(tmp_path) -> None:
    config = apply_overrides(debug(), ["efe.extrinsic=1.0", "training.episodes=4"])
    agent = SelfPriorAgent(config, ENV.observation_spec(), ENV.action_spec(), _PreferArmStraight())
    rssm = agent.world_model.rssm
    state = rssm.prior(rssm.initial(8), torch.zeros(8, 3))
    total, terms = agent.efe(state)
    _, proprio = agent.world_model.decode(state)
    torch.testing.assert_close(terms["extrinsic"], 0.5 * (proprio + 1.0).square().sum(-1))
    torch.testing.assert_close(total, terms["self_prior"] + terms["extrinsic"])
    run = train(config, tmp_path / "run", progress=False, preferred_prior=_PreferArmStraight())
    assert (run / "checkpoint.pt").is_file()


# -- learned costs -----------------------------------------------------------------------------


def test_a_learned_cost_plugged_in_is_trained_with_the_world_model_and_is_one_more_term() -> None:
    """Any :class:`~selfprior_mj.efe.LearnedCost` is handled as the privileged one is: the EFE
    adds its term by name (weight 1, after the others), it is registered under its
    ``module_name``, the world model's update trains it on the batch's ``cost_target`` and
    imagination sees it frozen."""
    config = debug()
    toy = ToyCost(config.rssm.deterministic)
    agent = debug_agent(config, learned_cost=toy)
    assert agent.learned_cost is toy and agent.efe.learned_cost is toy
    assert {"toy_head.head.weight", "toy_head.head.bias"} <= set(agent.state_dict())
    rssm = agent.world_model.rssm
    state = rssm.prior(rssm.initial(8), torch.zeros(8, 3))
    total, terms = agent.efe(state)
    assert list(terms) == ["self_prior", "toy"]
    torch.testing.assert_close(terms["toy"], toy.head(state.h).squeeze(-1))
    torch.testing.assert_close(total, terms["self_prior"] + terms["toy"])

    batch = tiny_batch() | {"cost_target": np.full((2, 6), 3.0, np.float32)}
    before = toy.head.weight.detach().clone()
    toy.learning.clear()
    metrics = agent.update(batch, np.random.default_rng(0))
    assert math.isfinite(metrics["loss/toy_head"]) and "efe/toy" in metrics
    assert not torch.equal(toy.head.weight, before)  # the world model's optimiser stepped it
    assert toy.learning[0] and not any(toy.learning[1:])  # frozen in imagination


def test_a_learned_cost_cannot_shadow_a_built_in_term() -> None:
    agent = debug_agent()
    toy = ToyCost(agent.config.rssm.deterministic)
    toy.name = "self_prior"
    with pytest.raises(ValueError, match="built-in"):
        ExpectedFreeEnergy(agent.config.efe, agent.world_model, agent.self_prior, None, toy)


def test_the_privileged_term_is_the_heads_distance_in_cm_and_replaces_the_self_prior() -> None:
    """Pipeline validation only: ``efe.privileged_reward`` selects :class:`PrivilegedDistance`,
    whose target is the true distance in cm while a sticker is on and 0 without one, and whose
    term is the head's prediction from ``[h, s]``: with ``efe.self_prior = 0`` the whole EFE."""
    config = apply_overrides(debug(), ["efe.self_prior=0", "efe.privileged_reward=true"])
    agent = debug_agent(config)
    head = agent.learned_cost
    assert isinstance(head, PrivilegedDistance) and head is agent.privileged_head
    assert head.target({"hand_to_sticker_distance": 0.05}) == pytest.approx(5.0)
    assert head.target({"hand_to_sticker_distance": math.nan}) == 0.0
    rssm = agent.world_model.rssm
    state = rssm.prior(rssm.initial(8), torch.zeros(8, 3))
    total, terms = agent.efe(state)
    assert list(terms) == ["privileged"]
    torch.testing.assert_close(total, head(torch.cat([state.h, state.s], -1)).squeeze(-1))
    assert debug_agent().learned_cost is None  # the paper's EFE has no learned cost
