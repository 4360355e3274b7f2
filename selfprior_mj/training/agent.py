r"""The deep active-inference agent: world model, self-prior, actor and utility, and one update.

One update (``SelfPriorAgent.update``) on a replay batch of B sequences of L steps:

1. World model by Eq. 14 (reconstruction + beta * free-nats-clamped KL).
2. Self-prior by Eq. 15 on the batch's embedded observations :math:`\hat o_t` (posterior states,
   gradients stopped), frames of sticker episodes weighted to ``sticker_fraction`` of the total;
   with ``self_prior.episodes = "random"`` only the sequences from babbling episodes.
3. Imagination: from posterior start states, the actor acts for H steps in the prior; each
   imagined state's EFE terms are computed, the world model and self-prior frozen (their
   parameters get no gradient; the actions' gradient flows through them).
4. Utility regresses the lambda-returns of EFE (bootstrapped by a slow copy); the actor lowers
   them, normalised by their 5-95th percentile range (EMA), plus the action-entropy term: by
   backpropagation through the imagined trajectory (``actor_critic.gradient = "dynamics"``, the
   default, as Dreamer does for continuous actions) or by the score function with the utility
   as baseline (``"reinforce"``).

Nothing but the agent's own observations enters 1-4. The only exception is the pipeline-
validation preset (``efe.privileged_reward``), whose head regresses the true hand-sticker
distance; it is a tool for finding pipeline bugs, never a result.
"""

from __future__ import annotations

import contextlib
import copy

import numpy as np
import torch
from dm_env import specs
from torch import Tensor, nn

from selfprior_mj.actor_critic import Actor, Utility, lambda_returns
from selfprior_mj.config import Config
from selfprior_mj.efe import ExpectedFreeEnergy, PreferredPrior
from selfprior_mj.encoder import normalise_proprioception
from selfprior_mj.self_prior import SelfPrior
from selfprior_mj.world_model import LatentState, WorldModel

__all__ = ["NonFiniteLoss", "SelfPriorAgent"]

_EDGE = 0.999999
"""Actions are clamped inside (-1, 1) before their log-probability (the tanh's inverse)."""


@contextlib.contextmanager
def _frozen(modules: list[nn.Module]):
    """Stops parameter gradients of ``modules`` (activations still carry gradients through)."""
    params = [p for m in modules for p in m.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


class NonFiniteLoss(RuntimeError):
    """A loss became NaN or infinite; the run stops, its last checkpoint intact."""


class SelfPriorAgent(nn.Module):
    """All networks of the agent and their optimisers.

    Arguments:
        config: The run's configuration.
        observation_spec: The task's observation spec (``proprioception``, ``tactile``).
        action_spec: The task's bounded action spec.
        preferred_prior: A fixed preferred distribution (used when ``efe.extrinsic > 0``).
    """

    def __init__(
        self,
        config: Config,
        observation_spec: dict[str, specs.BoundedArray],
        action_spec: specs.BoundedArray,
        preferred_prior: PreferredPrior | None = None,
    ) -> None:
        super().__init__()
        self.config = config
        tactile_shape = tuple(observation_spec["tactile"].shape)
        proprio = observation_spec["proprioception"]
        self.n_actions = int(action_spec.shape[0])
        self.register_buffer(
            "proprio_low", torch.tensor(np.array(proprio.minimum), dtype=torch.float32)
        )
        self.register_buffer(
            "proprio_high", torch.tensor(np.array(proprio.maximum), dtype=torch.float32)
        )
        self.world_model = WorldModel(
            config.encoder, config.rssm, tactile_shape, proprio.shape[0], self.n_actions
        )
        self.self_prior = SelfPrior(config.self_prior, config.encoder.embedding)
        ac = config.actor_critic
        features = config.rssm.stochastic + (
            config.rssm.deterministic if ac.inputs == "full" else 0
        )
        self.actor = Actor(features, self.n_actions, ac.hidden, ac.layers)
        self.utility = Utility(features, ac.hidden, ac.layers)
        self.utility_target = copy.deepcopy(self.utility).requires_grad_(False)
        latent = config.rssm.deterministic + config.rssm.stochastic
        self.privileged_head = (
            nn.Sequential(nn.Linear(latent, 200), nn.ELU(), nn.Linear(200, 1))
            if config.efe.privileged_reward
            else None
        )
        self.efe = ExpectedFreeEnergy(
            config.efe,
            self.world_model,
            self.self_prior,
            preferred_prior,
            self.privileged_head,
            config.self_prior.modalities,
            config.self_prior.representation,
        )
        self.register_buffer("return_scale", torch.tensor(1.0))
        wm_params = list(self.world_model.parameters())
        if self.privileged_head is not None:
            wm_params += list(self.privileged_head.parameters())
        self.optimisers = {
            "world_model": torch.optim.AdamW(wm_params, lr=config.rssm.lr),
            "self_prior": torch.optim.AdamW(self.self_prior.parameters(), lr=config.self_prior.lr),
            "actor": torch.optim.AdamW(self.actor.parameters(), lr=ac.lr),
            "utility": torch.optim.AdamW(self.utility.parameters(), lr=ac.utility_lr),
        }

    # -- observations -----------------------------------------------------------------------

    def normalise(self, proprioception: Tensor) -> Tensor:
        return normalise_proprioception(proprioception, self.proprio_low, self.proprio_high)

    def features(self, state: LatentState) -> Tensor:
        return state.features(self.config.actor_critic.inputs)

    def self_prior_input(self, state: LatentState) -> Tensor:
        """What the self-prior scores for ``state`` (:meth:`ExpectedFreeEnergy.self_prior_input`:
        this run's ``self_prior.modalities`` and ``representation``)."""
        return self.efe.self_prior_input(state)

    def self_prior_log_prob(self, state: LatentState) -> Tensor:
        """:math:`\\log \\tilde p(\\hat o)` of ``state`` under the self-prior (Eq. 15's density),
        on the representation the flow is trained on: the EFE's own self-prior term, negated."""
        return self.efe.self_prior_log_prob(state)

    def initial_state(self, batch: int) -> LatentState:
        return self.world_model.rssm.initial(batch, self.proprio_low.device)

    @torch.no_grad()
    def step(
        self,
        state: LatentState,
        prev_action: Tensor,
        tactile: Tensor,
        proprioception: Tensor,
        is_first: Tensor,
        deterministic: bool = False,
    ) -> tuple[Tensor, LatentState]:
        """Filters one observation per environment and returns actions and the new state."""
        rssm = self.world_model.rssm
        keep = (~is_first).float()[:, None]
        state = LatentState(state.h * keep, state.s * keep, state.mean, state.std)
        prior = rssm.prior(state, prev_action * keep)
        embedding = self.world_model.encoder(tactile, self.normalise(proprioception))
        mean, std = rssm.posterior(prior.h, embedding)
        sample = mean if deterministic else mean + std * torch.randn_like(std)
        posterior = LatentState(prior.h, sample, mean, std)
        action = self.actor(self.features(posterior), deterministic=deterministic)
        return action, posterior

    def step_one(
        self,
        state: LatentState,
        prev_action: Tensor,
        observation: dict[str, np.ndarray],
        first: bool,
        deterministic: bool = True,
    ) -> tuple[Tensor, LatentState]:
        """:meth:`step` for one environment's observation (numpy arrays), batch 1."""
        device = self.proprio_low.device
        return self.step(
            state,
            prev_action,
            torch.as_tensor(observation["tactile"], device=device)[None],
            torch.as_tensor(observation["proprioception"], device=device)[None],
            torch.tensor([bool(first)], device=device),
            deterministic,
        )

    # -- learning ---------------------------------------------------------------------------

    def _optimise(self, name: str, loss: Tensor, parameters: list[Tensor]) -> float:
        if not torch.isfinite(loss):
            raise NonFiniteLoss(f"the {name} loss is {loss.item()}")
        optimiser = self.optimisers[name]
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        norm = nn.utils.clip_grad_norm_(parameters, self.config.training.grad_clip)
        optimiser.step()
        return float(norm)

    def update(
        self, batch: dict[str, np.ndarray], rng: np.random.Generator, behaviour: bool = True
    ) -> dict[str, float]:
        """One update of every network on a replay batch (``behaviour=False``: the world model
        and the self-prior only); returns the logged scalars."""
        device = self.proprio_low.device
        data = {
            "tactile": torch.as_tensor(batch["tactile"], device=device),
            "proprioception": self.normalise(
                torch.as_tensor(batch["proprioception"], device=device)
            ),
            "prev_action": torch.as_tensor(batch["prev_action"], device=device),
            "is_first": torch.as_tensor(batch["is_first"], device=device),
        }
        metrics: dict[str, float] = {}

        # 1. World model (Eq. 14).
        loss, terms, posterior = self.world_model.loss(data)
        if self.privileged_head is not None:
            target = torch.as_tensor(batch["privileged"], device=device)
            latent = torch.cat([posterior.h, posterior.s], -1).detach()
            head_loss = (self.privileged_head(latent).squeeze(-1) - target).square().mean()
            loss = loss + head_loss
            metrics["loss/privileged_head"] = head_loss.item()
        params = [
            p for group in self.optimisers["world_model"].param_groups for p in group["params"]
        ]
        metrics["grad_norm/world_model"] = self._optimise("world_model", loss, params)
        metrics["loss/world_model"] = loss.item()
        metrics.update({f"loss/{k}": v.item() for k, v in terms.items()})
        posterior = posterior.detach()

        # 2. Self-prior (Eq. 15); skipped when EFE gives it no weight (nothing would use it).
        if self.config.efe.self_prior > 0:
            sequences, sticker = posterior, batch["sticker"]
            if self.config.self_prior.episodes == "random":  # babbling sequences only
                keep = batch["random"]
                sequences = posterior.index(torch.as_tensor(np.flatnonzero(keep), device=device))
                sticker = sticker[keep]
            if len(sticker):
                metrics.update(self._update_self_prior(sequences, sticker))

        # 3-4. Imagination, utility and actor.
        if behaviour:
            metrics.update(self.learn_behaviour(posterior.flatten(), rng))
        return metrics

    def learn_behaviour(self, start: LatentState, rng: np.random.Generator) -> dict[str, float]:
        """``actor_critic.updates`` actor-and-utility updates by imagination from ``start``
        (posterior states); returns the last one's scalars. Used by :meth:`update` and by
        ``training.offline``, so both honour the same setting."""
        for _ in range(self.config.actor_critic.updates):
            metrics = self._behaviour(start, rng)
        return metrics

    def _update_self_prior(
        self, posterior: LatentState, sticker_episodes: np.ndarray
    ) -> dict[str, float]:
        """Eq. 15 on the batch's embedded observations, sticker-episode frames weighted to
        ``sticker_fraction``."""
        device = self.proprio_low.device
        metrics: dict[str, float] = {}
        with torch.no_grad():
            embedded = self.self_prior_input(posterior)
        sticker = torch.as_tensor(sticker_episodes, device=device)[:, None].expand(
            embedded.shape[:2]
        )
        weights = self._sticker_weights(sticker.float())
        self.self_prior.update_statistics(embedded, weights)
        prior_loss, log_prob = self.self_prior.loss(embedded, weights)
        metrics["grad_norm/self_prior"] = self._optimise(
            "self_prior", prior_loss, list(self.self_prior.parameters())
        )
        metrics["loss/self_prior"] = prior_loss.item()
        if bool(sticker.any()):
            metrics["self_prior/log_prob_sticker_episodes"] = float(log_prob[sticker].mean())
        if bool((~sticker).any()):
            metrics["self_prior/log_prob_clean_episodes"] = float(log_prob[~sticker].mean())
        return metrics

    def _sticker_weights(self, sticker: Tensor) -> Tensor:
        fraction = self.config.self_prior.sticker_fraction
        n_sticker = sticker.sum()
        n_clean = sticker.numel() - n_sticker
        if n_sticker == 0 or n_clean == 0:
            return torch.ones_like(sticker)
        return (
            torch.where(sticker > 0, fraction / n_sticker, (1 - fraction) / n_clean)
            * sticker.numel()
        )

    def _behaviour(self, start: LatentState, rng: np.random.Generator) -> dict[str, float]:
        ac = self.config.actor_critic
        count = ac.start_states or len(start.h)
        if count < len(start.h):
            start = start.index(torch.as_tensor(rng.choice(len(start.h), count, replace=False)))
        dynamics = ac.gradient == "dynamics"
        rssm = self.world_model.rssm
        states, actions, log_probs = [start], [], []
        # Only the actor learns from imagination: the models it imagines with are frozen.
        frozen = [self.world_model, self.self_prior, self.utility_target]
        if self.privileged_head is not None:
            frozen.append(self.privileged_head)
        with _frozen(frozen), torch.set_grad_enabled(dynamics):
            state = start
            for _ in range(ac.horizon):
                distribution = self.actor.distribution(self.features(state))
                action = distribution.rsample() if dynamics else distribution.sample()
                if dynamics:
                    log_probs.append(distribution.log_prob(action.clamp(-_EDGE, _EDGE)))
                actions.append(action)
                state = rssm.prior(state, action)
                states.append(state)
            trajectory = LatentState.stack(states, dim=0)  # (H + 1, N, ...)
            future = LatentState(*(getattr(trajectory, k)[1:] for k in ("h", "s", "mean", "std")))
            costs, terms = self.efe(future)
            values = self.utility_target(self.features(trajectory))
            returns = lambda_returns(costs, values, ac.discount, ac.lambda_)
        with torch.no_grad():
            quantiles = torch.tensor([0.05, 0.95], device=returns.device)
            low, high = torch.quantile(returns.detach().flatten(), quantiles)
            self.return_scale.lerp_(torch.clamp(high - low, min=1.0), 0.01)
        features = self.features(trajectory).detach()
        baseline = self.utility(features[:-1])
        target = returns.detach()
        utility_loss = 0.5 * (baseline - target).square().mean()
        metrics = {
            "grad_norm/utility": self._optimise(
                "utility", utility_loss, list(self.utility.parameters())
            )
        }
        if dynamics:
            log_prob = torch.stack(log_probs)
        else:  # imagined without a graph: score the sampled actions again, with one
            distribution = self.actor.distribution(features[:-1])
            log_prob = distribution.log_prob(torch.stack(actions).clamp(-_EDGE, _EDGE))
        entropy = -log_prob.mean()
        if dynamics:  # lower the imagined returns directly, through the model (Dreamer)
            objective = (returns / self.return_scale).mean()
        else:  # score function with the utility as baseline
            advantage = ((target - baseline.detach()) / self.return_scale).detach()
            objective = (log_prob * advantage).mean()
        actor_loss = objective - self.config.efe.action_entropy * entropy
        metrics["grad_norm/actor"] = self._optimise(
            "actor", actor_loss, list(self.actor.parameters())
        )
        with torch.no_grad():
            for slow, fast in zip(
                self.utility_target.parameters(), self.utility.parameters(), strict=True
            ):
                slow.lerp_(fast, ac.target_update)
        metrics.update(
            {
                "loss/utility": utility_loss.item(),
                "loss/actor": actor_loss.item(),
                "actor/entropy": entropy.item(),
                "efe/total": float(costs.detach().mean()),
                "efe/return": float(returns.detach().mean()),
                "efe/return_scale": float(self.return_scale),
            }
        )
        metrics.update(
            {f"efe/{name}": float(value.detach().mean()) for name, value in terms.items()}
        )
        return metrics

    # -- checkpoints ------------------------------------------------------------------------

    def full_state(self) -> dict:
        return {
            "networks": self.state_dict(),
            "optimisers": {name: opt.state_dict() for name, opt in self.optimisers.items()},
        }

    def load_full_state(self, state: dict) -> None:
        self.load_state_dict(state["networks"])
        for name, opt in self.optimisers.items():
            opt.load_state_dict(state["optimisers"][name])
