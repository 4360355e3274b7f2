"""The deep agent (§3.2, Appendix A.2-A.3): shapes, the a_{t-1}/o_t pairing, episode boundaries,
free nats, lambda-returns, the self-prior's density, EFE signs, checkpoints and resume."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from selfprior_mj import tasks
from selfprior_mj.actor_critic import lambda_returns
from selfprior_mj.config import Config, SelfPriorConfig, apply_overrides, debug, paper, preset
from selfprior_mj.encoder import Decoder, Encoder
from selfprior_mj.policy import load_agent
from selfprior_mj.self_prior import SelfPrior
from selfprior_mj.training import Episode, Replay, SelfPriorAgent, extend, train
from selfprior_mj.training.loop import EpisodePlan, collect, make_envs
from selfprior_mj.world_model.rssm import free_nats

ENV = tasks.load("sticker_reach")


def _agent(config: Config | None = None) -> SelfPriorAgent:
    torch.manual_seed(0)
    return SelfPriorAgent(config or debug(), ENV.observation_spec(), ENV.action_spec())


# -- the paper's sizes ---------------------------------------------------------------------------


def test_paper_preset_matches_table_3() -> None:
    c = paper()
    assert c.encoder.channels == (4, 8, 16, 16) and c.encoder.kernels == (4, 4, 4, 2)
    assert (c.encoder.mlp_hidden, c.encoder.mlp_layers, c.encoder.embedding) == (32, 2, 64)
    assert (c.rssm.deterministic, c.rssm.stochastic, c.rssm.hidden) == (200, 30, 200)
    assert (c.rssm.free_nats, c.rssm.kl_scale, c.rssm.lr) == (3.0, 2.0, 1e-3)
    assert (c.self_prior.transforms, c.self_prior.hidden, c.self_prior.sticker_fraction) == (
        3,
        64,
        0.05,
    )
    a = c.actor_critic
    assert (a.hidden, a.layers, a.lr, a.discount, a.lambda_, a.horizon) == (
        200,
        3,
        1e-3,
        0.99,
        0.95,
        15,
    )
    assert c.efe.action_entropy == 1e-4 and c.efe.self_prior == 1.0
    assert c.efe.extrinsic == 0.0 and c.efe.information_gain == 0.0
    t = c.training
    assert (t.episode_length, t.initial_episodes, t.episodes, t.replay_episodes) == (
        1000,
        100,
        2000,
        450,
    )
    assert (t.updates_per_episode, t.batch, t.length, t.grad_clip) == (100, 50, 50, 100.0)
    assert (t.exploration_noise, t.policy_fraction, t.sticker_fraction) == (0.3, 0.5, 0.5)


def test_encoder_cnn_ends_at_the_64_d_embedding_and_decoders_restore_shapes() -> None:
    config = paper().encoder
    encoder, decoder = Encoder(config, (80, 30), 3), Decoder(config, (80, 30), 3)
    assert isinstance(encoder.tactile_out, torch.nn.Identity)  # 16 x 4 x 1 = 64, no projection
    e = encoder(torch.rand(2, 5, 80, 30), torch.rand(2, 5, 3))
    tactile, proprio = decoder(e)
    assert e.shape == (2, 5, 64) and tactile.shape == (2, 5, 80, 30) and proprio.shape == (2, 5, 3)


def test_world_model_and_imagination_shapes() -> None:
    agent = _agent(dataclasses.replace(debug(), rssm=paper().rssm))
    B, L = 3, 6
    batch = {
        "tactile": torch.rand(B, L, 80, 30),
        "proprioception": torch.rand(B, L, 3),
        "prev_action": torch.rand(B, L, 3),
        "is_first": torch.zeros(B, L, dtype=torch.bool),
    }
    loss, terms, posterior = agent.world_model.loss(batch)
    assert (
        loss.shape == () and posterior.h.shape == (B, L, 200) and posterior.s.shape == (B, L, 30)
    )
    assert set(terms) == {"tactile_nll", "proprioception_nll", "kl"}


# -- pairing and boundaries ------------------------------------------------------------------------


def test_environments_of_a_run_resumed_late_get_valid_seeds() -> None:
    """A run resumed at episode 640 asks for env seeds (seed + 7919 * 640) * 1000 + i > 2**32,
    which dm_control's RandomState refuses (it crashed ``--resume`` past ~540 episodes)."""
    config = apply_overrides(debug(), ["training.envs=2"])
    envs = make_envs(config, seed=3 + 7919 * 640)
    assert len(envs) == 2
    for env in envs:
        assert np.isfinite(env.reset().observation["proprioception"]).all()


def test_collected_episodes_pair_each_observation_with_the_action_before_it() -> None:
    config = apply_overrides(debug(), ["training.envs=1", "training.episode_length=12"])
    agent = _agent(config)
    envs = make_envs(config, seed=3)
    (episode,), _ = collect(
        agent, envs, [EpisodePlan("random", None)], config, np.random.default_rng(0)
    )
    assert len(episode) == 13  # o_0 .. o_12
    np.testing.assert_array_equal(episode.prev_action[0], 0.0)
    # Replay the recorded actions in a fresh copy of the env: o_t must follow from a_{t-1}.
    env = make_envs(config, seed=3)[0]
    env.task.attach_step = None
    time_step = env.reset()
    np.testing.assert_allclose(time_step.observation["proprioception"], episode.proprioception[0])
    for t in range(1, len(episode)):
        time_step = env.step(episode.prev_action[t])
        np.testing.assert_allclose(
            time_step.observation["proprioception"], episode.proprioception[t]
        )


def test_the_privileged_cost_is_the_distance_while_a_sticker_is_on_and_zero_without() -> None:
    """Pipeline validation only: cm to the sticker once attached (step 4 here), 0 before."""
    config = apply_overrides(
        debug(),
        ["training.envs=1", "training.episode_length=12", "efe.self_prior=0"]
        + ["efe.privileged_reward=true"],
    )
    agent = _agent(config)
    envs = make_envs(config, seed=3)
    (episode,), _ = collect(
        agent, envs, [EpisodePlan("random", 4)], config, np.random.default_rng(0)
    )
    np.testing.assert_array_equal(episode.privileged[:4], 0.0)
    assert (episode.privileged[4:] > 0).all() and (episode.privileged[4:] < 20).all()


def test_replay_sequences_stay_inside_episodes_and_keep_the_pairing() -> None:
    replay, rng = Replay(capacity=3), np.random.default_rng(0)
    for k in range(3):
        T = 20 + k
        marks = np.arange(T, dtype=np.float32) + 100 * k  # step index, per episode
        replay.add(
            Episode(
                tactile=np.zeros((T, 80, 30), np.uint8),
                proprioception=np.stack([marks] * 3, 1),
                prev_action=np.stack([marks - 1] * 3, 1) * (marks > 100 * k)[:, None],
                sticker=bool(k % 2),
                policy="random",
            )
        )
    batch = replay.sample(64, 8, rng)
    p, a = batch["proprioception"][..., 0], batch["prev_action"][..., 0]
    episode = (p // 100).astype(int)
    assert (episode == episode[:, :1]).all()  # never crosses an episode
    np.testing.assert_array_equal(np.diff(p, axis=1), 1.0)  # consecutive steps
    step = p % 100
    np.testing.assert_array_equal(a[step > 0], p[step > 0] - 1)  # a_{t-1} beside o_t
    np.testing.assert_array_equal(batch["is_first"], step == 0)
    np.testing.assert_array_equal(batch["sticker"], episode[:, 0] % 2 == 1)


def test_the_rssm_restarts_its_state_at_an_episode_start() -> None:
    rssm = _agent().world_model.rssm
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


# -- losses ------------------------------------------------------------------------------------------


def test_free_nats_stop_the_kl_gradient_below_three_nats() -> None:
    agent = _agent()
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
        assert float(loss) == value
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
        _, terms, _ = _agent(config).world_model.loss(batch)
        nll[std] = terms
    for name in ("tactile_nll", "proprioception_nll"):
        assert nll[0.5][name].item() == pytest.approx(4 * nll[1.0][name].item(), rel=1e-4)


@pytest.mark.parametrize("balance", [0.5, 0.8])
def test_kl_balance_keeps_the_value_and_shares_the_gradient(balance) -> None:
    from torch.distributions import kl_divergence

    from selfprior_mj.world_model.rssm import LatentState, _balanced

    leaves = [torch.randn(4, 3, requires_grad=True) for _ in range(4)]

    def states():
        pm, ps, qm, qs = leaves
        post = LatentState(pm, pm, pm, nn_softplus(ps) + 0.1)
        prior = LatentState(qm, qm, qm, nn_softplus(qs) + 0.1)
        return post, prior, kl_divergence(post.distribution, prior.distribution).sum(-1)

    nn_softplus = torch.nn.functional.softplus
    post, prior, kl = states()
    plain = torch.autograd.grad(kl.sum(), leaves)
    post, prior, kl = states()
    mixed = _balanced(post, prior, kl, balance)
    torch.testing.assert_close(mixed, kl)
    grads = torch.autograd.grad(mixed.sum(), leaves)
    for g, p, side in zip(grads, plain, ["post", "post", "prior", "prior"], strict=True):
        share = 2 * balance if side == "prior" else 2 * (1 - balance)
        torch.testing.assert_close(g, share * p)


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


def test_sticker_frames_are_weighted_to_the_configured_fraction() -> None:
    agent = _agent()
    sticker = torch.tensor([[1.0] * 4, [0.0] * 4, [0.0] * 4, [1.0] * 4])
    w = agent._sticker_weights(sticker)
    share = (w * sticker).sum() / w.sum()
    assert share == pytest.approx(agent.config.self_prior.sticker_fraction)


def test_efe_signs_familiar_observations_cost_less() -> None:
    """The self-prior term is -log p: a state whose embedded observation the flow finds likely
    has lower EFE; information gain enters with a minus sign (novelty lowers EFE)."""
    config = apply_overrides(debug(), ["efe.information_gain=1.0"])
    agent = _agent(config)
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
        _agent(apply_overrides(debug(), ["efe.extrinsic=1.0"]))


# -- config --------------------------------------------------------------------------------------------


def test_overrides_parse_and_bad_ones_say_what_is_valid() -> None:
    c = apply_overrides(
        preset("cpu"),
        [
            "training.episodes=80",
            "efe.information_gain=0.5",
            "training.sticker_attach=(5, 9)",
            "actor_critic.inputs=stochastic",
        ],
    )
    assert c.training.episodes == 80 and c.efe.information_gain == 0.5
    assert c.training.sticker_attach == (5, 9) and c.actor_critic.inputs == "stochastic"
    assert Config.from_dict(json.loads(json.dumps(c.to_dict()))) == c
    for bad, message in [
        ("training.epsiodes=3", "fields"),
        ("trainin.episodes=3", "sections"),
        ("training.episodes=many", "bad value"),
        ("episodes=3", "section"),
        ("actor_critic.inputs=both", "inputs"),
        ("training.length=5000", "length"),
    ]:
        with pytest.raises(ValueError, match=message):
            apply_overrides(preset("cpu"), [bad])
    with pytest.raises(ValueError, match="presets"):
        preset("gpu")


# -- end to end, checkpoints, resume ----------------------------------------------------------------


def test_a_tiny_run_trains_checkpoints_and_resumes(tmp_path) -> None:
    run = tmp_path / "run"
    config = apply_overrides(debug(), ["training.episodes=4", "training.checkpoint_every=2"])
    train(config, run, seed=0, progress=False)
    saved = torch.load(run / "checkpoint.pt", weights_only=False)
    assert saved["progress"]["episodes"] == 4 and saved["progress"]["updates"] == 2 * 2
    recorded = json.loads((run / "run.json").read_text())
    assert recorded["seed"] == 0 and "versions" in recorded and "git" in recorded
    assert Config.from_dict(json.loads((run / "config.json").read_text())) == config
    # Lengthen the finished run and resume it: the checkpoint's counters continue.
    with pytest.raises(ValueError, match="trained 4 episodes"):
        extend(run, 3)
    assert extend(run, 6) == dataclasses.replace(
        config, training=dataclasses.replace(config.training, episodes=6)
    )
    (extended,) = json.loads((run / "run.json").read_text())["extended"]
    assert (extended["from"], extended["to"], extended["trained_then"]) == (4, 6, 4)
    assert json.loads((run / "run.json").read_text())["seed"] == 0
    train(config, run, resume=True, progress=False)
    resumed = torch.load(run / "checkpoint.pt", weights_only=False)
    assert resumed["progress"]["episodes"] == 6 and resumed["progress"]["updates"] == 6
    assert len(list((run / "episodes").glob("*.npz"))) == 6
    assert json.loads((run / "config.json").read_text())["training"]["episodes"] == 6
    with pytest.raises(FileExistsError, match="resume"):
        train(config, run, seed=0, progress=False)


def test_checkpoint_round_trip_restores_every_network_and_the_policy(tmp_path) -> None:
    run = tmp_path / "run"
    train(apply_overrides(debug(), ["training.episodes=2"]), run, seed=1, progress=False)
    agent = load_agent(run)
    saved = torch.load(run / "checkpoint.pt", weights_only=False)["agent"]["networks"]
    for key, value in agent.model.state_dict().items():
        torch.testing.assert_close(value, saved[key])
    env = tasks.load("sticker_reach", seed=0, attach_step=0)
    time_step = env.reset()
    action = agent.act(time_step)
    assert action.shape == (3,) and np.all(np.abs(action) <= 1)
    assert "self_prior" in agent.expected_free_energy and math.isfinite(
        agent.expected_free_energy["total"]
    )
    again = load_agent(run)
    np.testing.assert_allclose(again.act(time_step), action, rtol=1e-5)  # deterministic acting


def test_a_non_finite_loss_stops_with_a_clear_message(tmp_path) -> None:
    from selfprior_mj.training import NonFiniteLoss

    run = tmp_path / "run"
    train(apply_overrides(debug(), ["training.episodes=2"]), run, seed=0, progress=False)
    checkpoint = torch.load(run / "checkpoint.pt", weights_only=False)
    networks = checkpoint["agent"]["networks"]
    networks["self_prior.var"].fill_(-1.0)  # the flow's standardisation turns NaN
    torch.save(checkpoint, run / "checkpoint.pt")
    data = json.loads((run / "config.json").read_text())
    data["training"]["episodes"] = 4
    (run / "config.json").write_text(json.dumps(data))
    before = (run / "checkpoint.pt").read_bytes()
    with pytest.raises(NonFiniteLoss, match="self_prior loss is nan.*checkpoint"):
        train(debug(), run, resume=True, progress=False)
    assert (run / "checkpoint.pt").read_bytes() == before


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


def test_pretraining_updates_the_world_model_before_the_actor(tmp_path) -> None:
    config = apply_overrides(debug(), ["training.episodes=4", "training.pretrain_updates=3"])
    run = train(config, tmp_path / "run", seed=0, progress=False)
    progress = torch.load(run / "checkpoint.pt", weights_only=False)["progress"]
    assert progress["updates"] == 3 + 2  # pretraining, then one batch of 2 regular updates
    agent = _agent(config)
    rng = np.random.default_rng(0)
    replay = Replay(4)
    for path in sorted((run / "episodes").glob("*.npz")):
        replay.add(Episode.load(path))
    actor = [p.clone() for p in agent.actor.parameters()]
    metrics = agent.update(replay.sample(2, 8, rng), rng, behaviour=False)
    assert "loss/world_model" in metrics and "loss/actor" not in metrics
    assert all(torch.equal(a, b) for a, b in zip(actor, agent.actor.parameters(), strict=True))


# -- the actor-critic on a world whose answer is known -------------------------------------------


class _KnownWorld:
    """A stand-in for the RSSM's prior: the first two features of ``h`` are a point that each
    action moves by 0.1 a (clipped to [-1, 1]^2), the next two a fixed target; the cost (the
    privileged head's slot) is 5 x their distance. The best action points at the target."""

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
        z = torch.zeros(n, config.rssm.stochastic)
        return LatentState(h, z, z, torch.ones_like(z))


class _Distance(torch.nn.Module):
    def forward(self, latent: torch.Tensor) -> torch.Tensor:
        return 5 * (latent[..., 0:2] - latent[..., 2:4]).norm(dim=-1, keepdim=True)


@pytest.mark.parametrize(("gradient", "updates"), [("dynamics", 60), ("reinforce", 300)])
def test_the_actor_learns_to_approach_a_target_in_a_known_world(gradient, updates) -> None:
    """Pipeline check of imagination, lambda-returns, utility and both actor gradients, apart
    from any learned model: after a few updates the actor's action points at the target."""
    config = apply_overrides(
        debug(),
        [
            "efe.self_prior=0",
            "efe.privileged_reward=true",
            f"actor_critic.gradient={gradient}",
            "actor_critic.start_states=0",
            "actor_critic.lr=1e-3",
        ],
    )
    agent = _agent(config)
    agent.privileged_head = agent.efe.privileged_head = _Distance()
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


def _tiny_batch() -> dict[str, np.ndarray]:
    """Two babbling sequences of 6 steps, one with a sticker."""
    return {
        "tactile": np.zeros((2, 6, 80, 30), np.float32),
        "proprioception": np.zeros((2, 6, 3), np.float32),
        "prev_action": np.zeros((2, 6, 3), np.float32),
        "is_first": np.eye(6, dtype=bool)[[0, 0]],
        "sticker": np.array([True, False]),
        "random": np.array([True, True]),
    }


def _assert_one_update_scores_the_self_prior(agent: SelfPriorAgent) -> None:
    """One update on a tiny batch (a sticker and a clean babbling sequence) gives finite
    self-prior loss and EFE term."""
    metrics = agent.update(_tiny_batch(), np.random.default_rng(0))
    assert math.isfinite(metrics["loss/self_prior"]) and math.isfinite(metrics["efe/self_prior"])


@pytest.mark.parametrize("modalities", ["touch+proprioception", "touch", "proprioception"])
def test_the_self_prior_sees_only_the_modalities_it_is_given(modalities) -> None:
    """Touch-only (the ablation of §4.2) must not depend on where the decoded hand is, nor
    proprioception-only on the decoded touch; the multimodal default is the embedding itself."""
    config = apply_overrides(debug(), [f"self_prior.modalities={modalities}"])
    agent = _agent(config)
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


def test_a_decoded_self_prior_sees_the_observation_the_state_predicts() -> None:
    """``representation = "decoded"``: the encoder's embedding of the decoded means, so what the
    decoders ignore (memory in h they do not draw) cannot reach the self-prior; ``likelihood``
    is the decoders' input and does not depend on them."""
    config = apply_overrides(debug(), ["self_prior.representation=decoded"])
    agent = _agent(config)
    wm = agent.world_model
    state = wm.rssm.prior(agent.initial_state(4), torch.zeros(4, agent.n_actions))
    with torch.no_grad():
        decoded = agent.self_prior_input(state)
        expected = wm.encoder(*wm.decoder(wm.rssm.predicted_embedding(state)))
        likelihood = wm.self_prior_input(state, "touch+proprioception", "likelihood")
        for p in wm.decoder.tactile.parameters():
            p.add_(1.0)
        assert torch.equal(likelihood, wm.self_prior_input(state, "touch+proprioception"))
        assert not torch.equal(decoded, agent.self_prior_input(state))
    torch.testing.assert_close(decoded, expected)
    _assert_one_update_scores_the_self_prior(agent)


def test_unknown_self_prior_representation_says_what_is_valid() -> None:
    with pytest.raises(ValueError, match="likelihood, decoded"):
        apply_overrides(debug(), ["self_prior.representation=pixels"])


def test_unknown_self_prior_modalities_say_what_is_valid() -> None:
    with pytest.raises(ValueError, match="touch\\+proprioception, touch, proprioception"):
        apply_overrides(debug(), ["self_prior.modalities=vision"])


@pytest.mark.parametrize("episodes", ["all", "random"])
def test_a_babbling_only_self_prior_never_learns_from_policy_episodes(episodes) -> None:
    """``self_prior.episodes = "random"`` (the authors' later code): the flow's parameters move
    only when the batch holds babbling sequences."""
    agent = _agent(apply_overrides(debug(), [f"self_prior.episodes={episodes}"]))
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


def test_replay_batches_say_which_sequences_come_from_babbling() -> None:
    replay = Replay(capacity=4)
    for k, policy in enumerate(["random", "agent"]):
        replay.add(
            Episode(
                np.zeros((8, 80, 30), np.uint8),
                np.full((8, 3), k, np.float32),
                np.zeros((8, 3), np.float32),
                sticker=False,
                policy=policy,
            )
        )
    batch = replay.sample(16, 4, np.random.default_rng(0))
    np.testing.assert_array_equal(batch["random"], batch["proprioception"][:, 0, 0] == 0)


def _optimiser_steps(agent: SelfPriorAgent, name: str) -> int:
    state = agent.optimisers[name].state
    return int(max(float(v["step"]) for v in state.values())) if state else 0


def test_actor_critic_updates_repeats_only_the_behaviour_learning() -> None:
    """``actor_critic.updates = 3``: one update steps the actor and the utility three times and
    the world model and the self-prior once."""
    agent = _agent(apply_overrides(debug(), ["actor_critic.updates=3"]))
    agent.update(_tiny_batch(), np.random.default_rng(0))
    steps = {name: _optimiser_steps(agent, name) for name in agent.optimisers}
    assert steps == {"world_model": 1, "self_prior": 1, "actor": 3, "utility": 3}
    with pytest.raises(ValueError, match="actor_critic.updates"):
        apply_overrides(debug(), ["actor_critic.updates=0"])
