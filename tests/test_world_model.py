"""The RSSM world model (selfprior_mj.world_model, Eq. 13, Appendix A.2.2): shapes, episode
boundaries, free nats, the likelihood's standard deviations, KL balance, and one filter step and
one imagination shared by acting, training, diagnostics and planning."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from conftest import debug_agent

from selfprior_mj import tasks
from selfprior_mj.config import RSSMConfig, apply_overrides, debug, paper
from selfprior_mj.training import SelfPriorAgent
from selfprior_mj.world_model import imagine, open_loop
from selfprior_mj.world_model.rssm import RSSM, free_nats

ENV = tasks.load("sticker_reach")


# -- shapes and episode boundaries -------------------------------------------------------------


def _random_batch(B: int, L: int) -> dict[str, torch.Tensor]:
    """A replay batch of B sequences of L random frames of the paper's body, none first."""
    return {
        "tactile": torch.rand(B, L, 80, 30),
        "proprioception": torch.rand(B, L, 3),
        "prev_action": torch.rand(B, L, 3),
        "is_first": torch.zeros(B, L, dtype=torch.bool),
    }


def test_world_model_and_imagination_shapes() -> None:
    agent = debug_agent(dataclasses.replace(debug(), rssm=paper().rssm))
    B, L = 3, 6
    batch = _random_batch(B, L)
    loss, terms, posterior = agent.world_model.loss(batch)
    assert (
        loss.shape == () and posterior.h.shape == (B, L, 200) and posterior.s.shape == (B, L, 30)
    )
    assert set(terms) == {"tactile_nll", "proprioception_nll", "kl"}


def test_the_rssm_restarts_its_state_at_an_episode_start() -> None:
    rssm = debug_agent().world_model.rssm
    torch.manual_seed(1)
    embeddings, actions = torch.randn(1, 6, 64), torch.randn(1, 6, 3)
    first = torch.tensor([[True, False, False, True, False, False]])
    torch.manual_seed(2)
    joined, _ = rssm.observe(embeddings, actions, first)
    torch.manual_seed(2)
    alone, _ = rssm.observe(embeddings[:, 3:], actions[:, 3:], first[:, 3:])
    # After the boundary the state does not depend on the first episode (only on noise draws,
    # so compare the deterministic part of the first step after it).
    h_after = rssm.prior(rssm.initial(1), torch.zeros(1, 3)).h
    torch.testing.assert_close(joined.h[:, 3], h_after)
    torch.testing.assert_close(alone.h[:, 0], h_after)


# -- losses ------------------------------------------------------------------------------------


def test_free_nats_stop_the_kl_gradient_below_three_nats() -> None:
    agent = debug_agent()
    wm = agent.world_model
    batch = {
        "tactile": torch.zeros(2, 4, 80, 30),
        "proprioception": torch.zeros(2, 4, 3),
        "prev_action": torch.zeros(2, 4, 3),
        "is_first": torch.zeros(2, 4, dtype=torch.bool),
    }
    _, terms, _ = wm.loss(batch)
    assert terms["kl"] < wm.config.free_nats  # a fresh model's KL is small
    loss, _, _ = wm.loss(batch)
    loss.backward()
    grads = [p.grad for p in wm.rssm.prior_net.parameters()]
    assert all(g is None or torch.count_nonzero(g) == 0 for g in grads)  # prior only meets the KL


def test_free_nats_over_steps_or_over_the_batch_by_hand() -> None:
    """Per step, a step under the free nats gets no gradient; over the batch, every step does
    while the mean is above them (KL 1 and 5 nats, 2 free nats)."""
    for over, value, grad in (("step", 3.5, [0.0, 0.5]), ("batch", 3.0, [0.5, 0.5])):
        kl = torch.tensor([1.0, 5.0], requires_grad=True)
        loss = free_nats(kl, 2.0, over)
        loss.backward()
        assert loss.item() == value
        assert kl.grad.tolist() == grad
    kl = torch.tensor([1.0, 2.0], requires_grad=True)
    free_nats(kl, 2.0, "batch").backward()  # mean 1.5 < 2: no gradient at all
    assert kl.grad.tolist() == [0.0, 0.0]


def test_likelihood_standard_deviations_scale_each_modality_nll() -> None:
    """Eq. 20's reconstruction term is a Gaussian NLL: halving a modality's std quadruples it."""
    batch = {
        "tactile": torch.rand(2, 4, 80, 30),
        "proprioception": torch.rand(2, 4, 3) * 2 - 1,
        "prev_action": torch.zeros(2, 4, 3),
        "is_first": torch.zeros(2, 4, dtype=torch.bool),
    }
    nll = {}
    for std in (1.0, 0.5):
        config = apply_overrides(
            debug(), [f"rssm.tactile_std={std}", f"rssm.proprioception_std={std}"]
        )
        torch.manual_seed(0)  # the same posterior samples for both
        _, terms, _ = debug_agent(config).world_model.loss(batch)
        nll[std] = terms
    for name in ("tactile_nll", "proprioception_nll"):
        assert nll[0.5][name].item() == pytest.approx(4 * nll[1.0][name].item(), rel=1e-4)


@pytest.mark.parametrize("latent", ["gaussian", "categorical"])
@pytest.mark.parametrize("balance", [0.5, 0.8])
def test_kl_balance_keeps_the_value_and_shares_the_gradient(latent, balance) -> None:
    from selfprior_mj.world_model.rssm import RSSM, LatentState, _balanced

    rssm = RSSM(RSSMConfig(stochastic=3, classes=4, latent=latent), embedding=5, n_actions=2)
    leaves = [torch.randn(4, 6 if latent == "gaussian" else 12, requires_grad=True) for _ in "pq"]

    def states():
        post, prior = (LatentState(x, x, *rssm._statistics(x)) for x in leaves)
        return post, prior, rssm.kl(post, prior)

    post, prior, kl = states()
    plain = torch.autograd.grad(kl.sum(), leaves)
    post, prior, kl = states()
    mixed = _balanced(rssm, post, prior, kl, balance)
    torch.testing.assert_close(mixed, kl)
    grads = torch.autograd.grad(mixed.sum(), leaves)
    for g, p, share in zip(grads, plain, [2 * (1 - balance), 2 * balance], strict=True):
        torch.testing.assert_close(g, share * p)


# -- a categorical state (DreamerV3's) ---------------------------------------------------------


def _categorical_rssm(unimix: float = 0.01) -> RSSM:
    config = RSSMConfig(latent="categorical", stochastic=4, classes=5, unimix=unimix)
    return RSSM(config, embedding=8, n_actions=2)


def test_a_categorical_state_is_one_hot_groups_mixed_with_the_uniform() -> None:
    torch.manual_seed(0)
    rssm = _categorical_rssm(unimix=0.1)
    probs, std = rssm._statistics(10 * torch.randn(3, 20))
    groups = probs.view(3, 4, 5)
    torch.testing.assert_close(groups.sum(-1), torch.ones(3, 4))
    assert groups.min() >= 0.1 / 5 - 1e-7  # no class below its uniform share
    torch.testing.assert_close(std, (probs * (1 - probs)).sqrt())
    sample = rssm._sample(probs, std).view(3, 4, 5)
    torch.testing.assert_close(sample.detach(), sample.detach().round())  # one-hot, to rounding
    torch.testing.assert_close(sample.detach().sum(-1), torch.ones(3, 4))
    assert rssm.initial(2).s.shape == (2, 20)


def test_categorical_samples_follow_their_probabilities_with_straight_through_gradients() -> None:
    torch.manual_seed(0)
    rssm = _categorical_rssm()
    logits = torch.randn(1, 20, requires_grad=True)
    probs, std = rssm._statistics(logits)
    many = rssm._sample(probs.expand(20_000, -1), std.expand(20_000, -1))
    torch.testing.assert_close(many.detach().mean(0), probs[0].detach(), atol=0.015, rtol=0)
    weights = torch.randn(20)
    sample = rssm._sample(probs, std)
    (grad_sample,) = torch.autograd.grad((sample * weights).sum(), logits, retain_graph=True)
    (grad_probs,) = torch.autograd.grad((probs * weights).sum(), logits)
    torch.testing.assert_close(grad_sample, grad_probs)


def test_without_sampling_a_categorical_state_takes_each_groups_most_probable_class() -> None:
    from selfprior_mj.world_model.rssm import LatentState

    torch.manual_seed(0)
    rssm = _categorical_rssm()
    start = LatentState(torch.randn(3, rssm.config.deterministic), *([torch.zeros(3, 20)] * 3))
    prior = rssm.prior(start, torch.zeros(3, 2), sample=False)
    expected = prior.mean.view(3, 4, 5).argmax(-1)
    torch.testing.assert_close(prior.s.view(3, 4, 5).argmax(-1), expected)
    torch.testing.assert_close(prior.s.sum(-1), torch.full((3,), 4.0))  # one-hot groups
    posterior, _ = rssm.filter_step(
        start, torch.zeros(3, 2), torch.randn(3, 8), torch.zeros(3, dtype=torch.bool), True
    )
    torch.testing.assert_close(posterior.s, rssm._mode(posterior.mean))
    assert set(posterior.s.unique().tolist()) == {0.0, 1.0}
    gaussian = RSSM(RSSMConfig(), embedding=8, n_actions=2)
    mean = torch.randn(3, 30)
    assert gaussian._mode(mean) is mean


def test_the_categorical_kl_is_the_sum_over_groups_of_each_groups_kl() -> None:
    from torch.distributions import Categorical, Independent, kl_divergence

    from selfprior_mj.world_model.rssm import LatentState

    torch.manual_seed(0)
    rssm = _categorical_rssm()
    p, q = (rssm._statistics(torch.randn(6, 20)) for _ in "pq")
    state = lambda stats: LatentState(torch.zeros(6, 1), stats[0], *stats)
    expected = kl_divergence(
        Independent(Categorical(probs=p[0].view(6, 4, 5)), 1),
        Independent(Categorical(probs=q[0].view(6, 4, 5)), 1),
    )
    torch.testing.assert_close(rssm.kl(state(p), state(q)), expected)
    assert (rssm.kl(state(p), state(p)).abs() < 1e-6).all()


def test_a_categorical_agent_filters_imagines_and_trains_its_world_model() -> None:
    torch.manual_seed(0)
    config = apply_overrides(
        debug(),
        ["rssm.latent=categorical", "rssm.stochastic=4", "rssm.classes=5", "rssm.free_nats=0"],
    )
    agent = debug_agent(config)
    B, L = 2, 5
    batch = _random_batch(B, L)
    loss, _, posterior = agent.world_model.loss(batch)
    assert posterior.s.shape == (B, L, 20) and torch.isfinite(loss)
    loss.backward()
    assert agent.world_model.rssm.prior_net[-1].weight.grad.abs().sum() > 0
    start = posterior.detach().flatten()
    policy = lambda state, tau: (torch.zeros(state.h.shape[0], 3), None)
    future = imagine(agent.world_model.rssm.prior, start, policy, horizon=3).future
    assert future.s.shape[-1] == 20
    assert torch.isfinite(agent.efe(future.flatten())[0]).all()


# -- one filter step, one imagination ----------------------------------------------------------


def test_acting_and_observe_share_one_filter_step(monkeypatch) -> None:
    """``SelfPriorAgent.step`` (acting) and ``RSSM.observe`` (training) both filter through
    ``RSSM.filter_step``, and agree on the first frame of an episode."""
    torch.manual_seed(0)
    agent = SelfPriorAgent(debug(), ENV.observation_spec(), ENV.action_spec())
    rssm = agent.world_model.rssm
    calls = []
    step = rssm.filter_step

    def counting(*args, **kwargs):
        calls.append(1)
        return step(*args, **kwargs)

    monkeypatch.setattr(rssm, "filter_step", counting)
    tactile, proprio = torch.rand(2, 3, 80, 30), torch.rand(2, 3, 3) * 0.01
    actions = torch.rand(2, 3, 3) * 2 - 1
    first = torch.tensor([[True, False, False]] * 2)
    with torch.no_grad():
        embedding = agent.world_model.encoder({"tactile": tactile}, agent.normalise(proprio))
        posterior, _ = rssm.observe(embedding, actions, first)
    assert len(calls) == 3
    _, state = agent.step(
        agent.initial_state(2),
        actions[:, 0],
        {"tactile": tactile[:, 0]},
        proprio[:, 0],
        first[:, 0],
    )
    assert len(calls) == 4
    torch.testing.assert_close(state.mean, posterior.mean[:, 0])
    torch.testing.assert_close(state.h, posterior.h[:, 0])


def test_imagination_of_an_open_loop_plan_is_the_prior_step_by_step() -> None:
    torch.manual_seed(0)
    agent = SelfPriorAgent(debug(), ENV.observation_spec(), ENV.action_spec())
    rssm = agent.world_model.rssm
    start = rssm.prior(rssm.initial(4), torch.zeros(4, 3))
    plan = torch.rand(5, 3) * 2 - 1
    torch.manual_seed(7)
    rollout = imagine(rssm.prior, start, open_loop(plan), horizon=5)
    torch.manual_seed(7)
    state = start
    for t in range(5):
        state = rssm.prior(state, plan[t].expand(4, -1))
        assert torch.equal(rollout.states.h[t + 1], state.h)
        assert torch.equal(rollout.future.s[t], state.s)
    assert rollout.actions.shape == (5, 4, 3) and rollout.log_probs is None


def test_training_diagnostics_and_planning_all_imagine_through_one_rollout(monkeypatch) -> None:
    """The actor-critic's update, the diagnostics' open-loop probes and the planner all call
    ``world_model.imagine``."""
    import selfprior_mj.training.agent as agent_module
    from selfprior_mj.probes import diagnostics, planning

    calls = []

    def counting(*args, **kwargs):
        calls.append(kwargs.get("horizon", args[3] if len(args) > 3 else None))
        return imagine(*args, **kwargs)

    for module in (agent_module, diagnostics, planning):
        monkeypatch.setattr(module, "imagine", counting)
    torch.manual_seed(0)
    config = debug()
    agent = SelfPriorAgent(config, ENV.observation_spec(), ENV.action_spec())
    state = agent.initial_state(1)
    agent._learn_behaviour_once(agent.initial_state(8), np.random.default_rng(0))
    with torch.no_grad():
        diagnostics._imagined_efe(agent, state, np.zeros((4, 3)), samples=2)
        planning.plan_first_action(
            agent.world_model.rssm.prior, lambda s: s.h.sum(-1), state, 3, sequences=4, horizon=3
        )
    assert calls == [config.actor_critic.horizon, 4, 3]
