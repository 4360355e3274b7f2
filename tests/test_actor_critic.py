"""The actor-critic (selfprior_mj.actor_critic, Appendix A.2.3): lambda-returns by hand, an actor
that learns the answer of a world whose answer is known, and repeated behaviour updates."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import debug_agent, tiny_batch

from selfprior_mj.actor_critic import lambda_returns
from selfprior_mj.config import Config, apply_overrides, debug
from selfprior_mj.training import SelfPriorAgent


def test_lambda_returns_match_a_hand_computation() -> None:
    costs = torch.tensor([1.0, 2.0, 3.0])
    values = torch.tensor([10.0, 20.0, 30.0, 40.0])
    gamma, lam = 0.9, 0.5
    r2 = 3.0 + gamma * ((1 - lam) * 40.0 + lam * 40.0)  # G_H = g(s_H)
    r1 = 2.0 + gamma * ((1 - lam) * 30.0 + lam * r2)
    r0 = 1.0 + gamma * ((1 - lam) * 20.0 + lam * r1)
    torch.testing.assert_close(
        lambda_returns(costs, values, gamma, lam), torch.tensor([r0, r1, r2])
    )
    # lambda = 0: one-step bootstraps; lambda = 1, gamma = 1: sums of costs plus the last value.
    torch.testing.assert_close(
        lambda_returns(costs, values, gamma, 0.0), costs + gamma * values[1:]
    )
    torch.testing.assert_close(
        lambda_returns(costs, values, 1.0, 1.0), torch.tensor([46.0, 45.0, 43.0])
    )


# -- the actor-critic on a world whose answer is known -----------------------------------------


class _KnownWorld:
    """A stand-in for the RSSM's prior: the first two features of ``h`` are a point that each
    action moves by 0.1 a (clipped to [-1, 1]^2), the next two a fixed target; the cost (a
    learned cost's slot, :class:`_Distance`) is 5 x their distance. The best action points at
    the target."""

    @staticmethod
    def prior(state, action):
        from selfprior_mj.world_model import LatentState

        point = (state.h[..., :2] + 0.1 * action[..., :2]).clamp(-1, 1)
        return LatentState(
            torch.cat([point, state.h[..., 2:]], -1), state.s, state.mean, state.std
        )

    @staticmethod
    def starts(config: Config, n: int, generator: torch.Generator):
        from selfprior_mj.world_model import LatentState

        h = torch.zeros(n, config.rssm.deterministic)
        h[:, :4] = torch.rand(n, 4, generator=generator) * 2 - 1
        z = torch.zeros(n, config.rssm.state_size)
        return LatentState(h, z, z, torch.ones_like(z))


class _Distance(torch.nn.Module):
    """The known world's cost, plugged in as a learned cost (with nothing to learn)."""

    name = "distance"
    module_name = "distance"

    def cost(self, state) -> torch.Tensor:
        return 5 * (state.h[..., 0:2] - state.h[..., 2:4]).norm(dim=-1)


@pytest.mark.parametrize(("gradient", "updates"), [("dynamics", 60), ("reinforce", 300)])
def test_the_actor_learns_to_approach_a_target_in_a_known_world(gradient, updates) -> None:
    """Pipeline check of imagination, lambda-returns, utility and both actor gradients, apart
    from any learned model: after a few updates the actor's action points at the target."""
    config = apply_overrides(
        debug(),
        [
            "efe.self_prior=0",
            f"actor_critic.gradient={gradient}",
            "actor_critic.start_states=0",
            "actor_critic.lr=1e-3",
        ],
    )
    agent = debug_agent(config, learned_cost=_Distance())
    agent.world_model.rssm.prior = _KnownWorld.prior
    generator, rng = torch.Generator().manual_seed(0), np.random.default_rng(0)
    for _ in range(updates):
        agent._learn_behaviour_once(_KnownWorld.starts(config, 256, generator), rng)
    with torch.no_grad():
        states = _KnownWorld.starts(config, 500, generator)
        action = agent.actor(agent.features(states), deterministic=True)[:, :2]
        wanted = states.h[:, 2:4] - states.h[:, :2]
        cosine = torch.nn.functional.cosine_similarity(action, wanted, dim=-1)
    far = wanted.norm(dim=-1) > 0.3
    assert cosine[far].median() > 0.9, float(cosine[far].median())


# -- repeated behaviour updates ----------------------------------------------------------------


def _optimiser_steps(agent: SelfPriorAgent, name: str) -> int:
    state = agent.optimisers[name].state
    return int(max(float(v["step"]) for v in state.values())) if state else 0


def test_actor_critic_updates_repeats_only_the_behaviour_learning() -> None:
    """``actor_critic.updates = 3``: one update steps the actor and the utility three times and
    the world model and the self-prior once."""
    agent = debug_agent(apply_overrides(debug(), ["actor_critic.updates=3"]))
    agent.update(tiny_batch(), np.random.default_rng(0))
    steps = {name: _optimiser_steps(agent, name) for name in agent.optimisers}
    assert steps == {"world_model": 1, "self_prior": 1, "actor": 3, "utility": 3}
    with pytest.raises(ValueError, match="actor_critic.updates"):
        apply_overrides(debug(), ["actor_critic.updates=0"])
