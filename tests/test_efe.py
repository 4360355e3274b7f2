"""Expected free energy of imagined states (selfprior_mj.efe, Eq. 6 with the self-prior split
out): the signs of the self-prior and information-gain terms, and a user's fixed preferred prior
as the extrinsic term."""

from __future__ import annotations

import pytest
import torch
from conftest import debug_agent

from selfprior_mj import tasks
from selfprior_mj.config import apply_overrides, debug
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

    def log_prob(self, tactile: torch.Tensor, proprioception: torch.Tensor) -> torch.Tensor:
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
