r"""The deep active-inference agent: world model, self-prior, actor and utility, and one update.

One update (``SelfPriorAgent.update``) on a replay batch of B sequences of L steps reads as the
paper's pieces, one method each (equation numbers count the paper's numbered equations, its
first being ``\label{equation_3}``; ``docs/equations.md`` maps each to its code):

1. ``_learn_world_model``: variational free energy, Eq. 20 (``\label{eq:continuous_free_energy}``):
   reconstruction + beta * the free-nats-clamped KL.
2. ``_learn_self_prior``: the self-prior objective, Eq. 14 (§3.2), on the batch's embedded
   observations :math:`\hat o_t` (posterior states, gradients stopped), frames of sticker
   episodes weighted to ``sticker_fraction`` of the total; with ``self_prior.episodes =
   "random"`` only the sequences from babbling episodes.
3. ``_imagine_returns``: one imagination (``world_model.imagine``) from posterior start states
   under the actor for H steps, the expected free energy of every imagined state (Eqs. 6-7) and
   its lambda-returns (Eq. 21, Appendix A.2.3), with the world model, self-prior and slow utility
   frozen (their parameters get no gradient; the actions' gradient flows through them).
4. ``_learn_behaviour_once``: the utility regresses the lambda-returns; the actor lowers them,
   normalised by their 5-95th percentile range (EMA), plus the action-entropy term: by
   backpropagation through the imagined trajectory (``actor_critic.gradient = "dynamics"``, the
   default, as Dreamer does for continuous actions) or by the score function with the utility
   as baseline (``"reinforce"``).

With ``training.compile`` the three heavy pieces (the world-model loss, the self-prior loss and
the imagination with its returns) run through ``torch.compile``; the same code runs eagerly
without it (for debugging, and wherever compilation is unavailable).

Nothing but the agent's own observations enters 1-4. The only exception is a learned cost
(:class:`~selfprior_mj.efe.LearnedCost`), whose per-step target comes from the task: the agent
trains it in step 1 beside the world model, on the posterior states with their gradients
stopped, freezes it in step 3 and the EFE adds its term. The paper's agent has none; the one a
config can select (``efe.privileged_reward``, :mod:`selfprior_mj.efe.privileged`) is a tool for
finding pipeline bugs, never a result.
"""

from __future__ import annotations

import contextlib
import copy
import time

import numpy as np
import torch
from dm_env import specs
from torch import Tensor, nn

from selfprior_mj.actor_critic import Actor, Utility, lambda_returns
from selfprior_mj.config import Config
from selfprior_mj.efe import ExpectedFreeEnergy, LearnedCost, PreferredPrior, learned_cost_for
from selfprior_mj.encoder import Skin, normalise_proprioception
from selfprior_mj.self_prior import SelfPrior
from selfprior_mj.world_model import Imagination, LatentState, WorldModel, imagine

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
        observation_spec: The task's observation spec: ``proprioception`` and one taxel grid
            per skin patch (``tactile`` on the bodies with one).
        action_spec: The task's bounded action spec.
        preferred_prior: A fixed preferred distribution (used when ``efe.extrinsic > 0``).
        learned_cost: A :class:`~selfprior_mj.efe.LearnedCost` (an ``nn.Module``) to learn and
            add to the EFE; by default the one the config selects
            (:func:`~selfprior_mj.efe.learned_cost_for`), if any. It is registered under its
            ``module_name`` and is :attr:`learned_cost`.
    """

    def __init__(
        self,
        config: Config,
        observation_spec: dict[str, specs.BoundedArray],
        action_spec: specs.BoundedArray,
        preferred_prior: PreferredPrior | None = None,
        learned_cost: LearnedCost | None = None,
    ) -> None:
        super().__init__()
        self.config = config
        patches = {
            key: tuple(spec.shape)
            for key, spec in observation_spec.items()
            if key != "proprioception"
        }
        proprio = observation_spec["proprioception"]
        self.n_actions = int(action_spec.shape[0])
        self.register_buffer(
            "proprio_low", torch.tensor(np.array(proprio.minimum), dtype=torch.float32)
        )
        self.register_buffer(
            "proprio_high", torch.tensor(np.array(proprio.maximum), dtype=torch.float32)
        )
        self.world_model = WorldModel(
            config.encoder, config.rssm, patches, proprio.shape[0], self.n_actions
        )
        self.self_prior = SelfPrior(config.self_prior, config.encoder.embedding)
        ac = config.actor_critic
        features = config.rssm.state_size + (
            config.rssm.deterministic if ac.inputs == "full" else 0
        )
        self.actor = Actor(features, self.n_actions, ac.hidden, ac.layers)
        self.utility = Utility(features, ac.hidden, ac.layers)
        self.utility_target = copy.deepcopy(self.utility).requires_grad_(False)
        if learned_cost is None:  # after the actor-critic, whose initial weights stay the same
            latent = config.rssm.deterministic + config.rssm.state_size
            learned_cost = learned_cost_for(config.efe, latent)
        self._learned_cost_name = None
        if learned_cost is not None:
            self.add_module(learned_cost.module_name, learned_cost)
            self._learned_cost_name = learned_cost.module_name
        self.efe = ExpectedFreeEnergy(
            config.efe,
            self.world_model,
            self.self_prior,
            preferred_prior,
            learned_cost,
            config.self_prior.modalities,
        )
        self.register_buffer("return_scale", torch.tensor(1.0))
        wm_params = list(self.world_model.parameters())
        if learned_cost is not None:  # trained with the world model, by its optimiser
            wm_params += list(learned_cost.parameters())
        self.optimisers = {
            "world_model": torch.optim.AdamW(wm_params, lr=config.rssm.lr),
            "self_prior": torch.optim.AdamW(self.self_prior.parameters(), lr=config.self_prior.lr),
            "actor": torch.optim.AdamW(self.actor.parameters(), lr=ac.lr),
            "utility": torch.optim.AdamW(self.utility.parameters(), lr=ac.utility_lr),
        }
        # The heavy pieces of an update, compiled once per run when ``training.compile`` is set
        # (acting, at batch 1 to 8, stays eager: compiling does not speed it up).
        fast = {
            "world_model_loss": self.world_model.loss,
            "self_prior_loss": self.self_prior.loss,
            "imagine_returns": self._imagine_returns,
        }
        self.compile_seconds = 0.0
        """Wall time of the compiled pieces' first calls, where ``torch.compile`` compiles (0
        without ``training.compile``); the training loop reports it as its own stage."""
        if config.training.compile:
            fast = {name: self._timed_first_call(torch.compile(fn)) for name, fn in fast.items()}
        self._fast = fast

    def _timed_first_call(self, fn):
        """``fn``, adding the wall time of its first call to :attr:`compile_seconds`."""
        called = False

        def timed(*args, **kwargs):
            nonlocal called
            if called:
                return fn(*args, **kwargs)
            start = time.perf_counter()
            out = fn(*args, **kwargs)
            called = True
            self.compile_seconds += time.perf_counter() - start
            return out

        return timed

    @property
    def learned_cost(self) -> LearnedCost | None:
        """The learned cost the EFE adds (registered under its ``module_name``), if any."""
        return self._modules[self._learned_cost_name] if self._learned_cost_name else None

    # -- observations -----------------------------------------------------------------------

    def normalise(self, proprioception: Tensor) -> Tensor:
        return normalise_proprioception(proprioception, self.proprio_low, self.proprio_high)

    def features(self, state: LatentState) -> Tensor:
        return state.features(self.config.actor_critic.inputs)

    def self_prior_input(self, state: LatentState) -> Tensor:
        """What the self-prior scores for ``state`` (:meth:`ExpectedFreeEnergy.self_prior_input`:
        this run's ``self_prior.modalities``)."""
        return self.efe.self_prior_input(state)

    def self_prior_log_prob(self, state: LatentState) -> Tensor:
        """:math:`\\log \\tilde p(\\hat o)` of ``state`` under the self-prior (Eq. 14's density),
        on the input the flow is trained on: the EFE's own self-prior term, negated."""
        return self.efe.self_prior_log_prob(state)

    def initial_state(self, batch: int) -> LatentState:
        return self.world_model.rssm.initial(batch, self.proprio_low.device)

    @torch.no_grad()
    def step(
        self,
        state: LatentState,
        prev_action: Tensor,
        skin: Skin,
        proprioception: Tensor,
        is_first: Tensor,
        deterministic: bool = False,
    ) -> tuple[Tensor, LatentState]:
        """Filters one observation per environment (``RSSM.filter_step``) and returns the
        actions of :math:`q(a|s)` and the new posterior state. ``skin`` holds each patch's
        taxels ``(N, U, V)`` under its observation name."""
        embedding = self.world_model.encoder(skin, self.normalise(proprioception))
        posterior, _ = self.world_model.rssm.filter_step(
            state, prev_action, embedding, is_first, deterministic
        )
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
            {
                patch: torch.as_tensor(observation[patch], device=device)[None]
                for patch in self.world_model.patches
            },
            torch.as_tensor(observation["proprioception"], device=device)[None],
            torch.tensor([bool(first)], device=device),
            deterministic,
        )

    # -- learning ---------------------------------------------------------------------------

    def update(
        self, batch: dict[str, np.ndarray], rng: np.random.Generator, behaviour: bool = True
    ) -> dict[str, float]:
        """One update of every network on a replay batch (``behaviour=False``: the world model
        and the self-prior only); returns the logged scalars.

        ``rng`` is the training's numpy stream (it draws the imagination starts); torch's
        global stream draws every sample of the networks.
        """
        data = self._batch_tensors(batch)
        metrics: dict[str, float] = {}
        posterior = self._learn_world_model(data, batch, metrics)
        if self.config.efe.self_prior > 0:  # nothing would use a self-prior of weight 0
            self._learn_self_prior(posterior, batch, metrics)
        if behaviour:
            metrics.update(self.learn_behaviour(posterior.flatten(), rng))
        return metrics

    @torch.no_grad()
    def posterior_states(self, batch: dict[str, np.ndarray]) -> LatentState:
        """The posterior states ``(B, T, ...)`` of a replay batch (Eq. 13, filtering), learning
        nothing: the imagination starts the actor-critic trains from."""
        data = self._batch_tensors(batch)
        wm = self.world_model
        embeddings = wm.embed(data)
        posterior, _ = wm.rssm.observe(embeddings, data["prev_action"], data["is_first"])
        return posterior

    def learn_behaviour(self, start: LatentState, rng: np.random.Generator) -> dict[str, float]:
        """``actor_critic.updates`` actor-and-utility updates by imagination from ``start``
        (posterior states); returns the last one's scalars. Used by :meth:`update` and by
        ``probes.offline``, so both honour the same setting."""
        for _ in range(self.config.actor_critic.updates):
            metrics = self._learn_behaviour_once(start, rng)
        return metrics

    # The pieces of an update, in the paper's order.

    def _batch_tensors(self, batch: dict[str, np.ndarray]) -> dict[str, Tensor]:
        device = self.proprio_low.device
        return {
            **{
                patch: torch.as_tensor(batch[patch], device=device)
                for patch in self.world_model.patches
            },
            "proprioception": self.normalise(
                torch.as_tensor(batch["proprioception"], device=device)
            ),
            "prev_action": torch.as_tensor(batch["prev_action"], device=device),
            "is_first": torch.as_tensor(batch["is_first"], device=device),
        }

    def _learn_world_model(
        self, data: dict[str, Tensor], batch: dict[str, np.ndarray], metrics: dict[str, float]
    ) -> LatentState:
        """Variational free energy, Eq. 20 (``\\label{eq:continuous_free_energy}``), on the
        batch (``WorldModel.loss``); returns the posterior states, detached."""
        loss, terms, posterior = self._fast["world_model_loss"](data)
        cost = self.learned_cost
        if cost is not None:  # its regression on the posterior states, which it does not shape
            target = torch.as_tensor(batch["cost_target"], device=loss.device)
            cost_loss = cost.loss(posterior.detach(), target)
            loss = loss + cost_loss
            metrics[f"loss/{cost.module_name}"] = cost_loss.item()
        params = [
            p for group in self.optimisers["world_model"].param_groups for p in group["params"]
        ]
        metrics["grad_norm/world_model"] = self._optimise("world_model", loss, params)
        metrics["loss/world_model"] = loss.item()
        metrics.update({f"loss/{k}": v.item() for k, v in terms.items()})
        return posterior.detach()

    def _learn_self_prior(
        self, posterior: LatentState, batch: dict[str, np.ndarray], metrics: dict[str, float]
    ) -> None:
        """The self-prior objective, Eq. 14 (§3.2, unlabelled: :math:`\\min_\\xi \\mathbb
        E_{o \\sim \\mathcal D}[-\\log \\tilde p_\\xi(o)]`), on the batch's embedded observations
        (posterior states), sticker-episode frames weighted to ``self_prior.sticker_fraction``
        (§4.2); with ``self_prior.episodes = "random"`` on the babbling sequences only."""
        sticker = batch["sticker"]
        if self.config.self_prior.episodes == "random":
            keep = batch["random"]
            index = torch.as_tensor(np.flatnonzero(keep), device=posterior.h.device)
            posterior = posterior.index(index)
            sticker = sticker[keep]
        if not len(sticker):
            return
        with torch.no_grad():
            embedded = self.self_prior_input(posterior)
        on = torch.as_tensor(sticker, device=embedded.device)[:, None].expand(embedded.shape[:2])
        loss, log_prob, metrics["grad_norm/self_prior"] = self.fit_self_prior(
            embedded, self._sticker_weights(on.float())
        )
        metrics["loss/self_prior"] = loss
        if bool(on.any()):
            metrics["self_prior/log_prob_sticker_episodes"] = float(log_prob[on].mean())
        if bool((~on).any()):
            metrics["self_prior/log_prob_clean_episodes"] = float(log_prob[~on].mean())

    def fit_self_prior(self, embedded: Tensor, weights: Tensor) -> tuple[float, Tensor, float]:
        """One gradient step of Eq. 14 on the self-prior inputs ``embedded`` (``(..., features)``,
        detached) with per-row ``weights``, at the self-prior optimiser's learning rate; returns
        the loss, the per-row log-densities before the step and the gradient norm. The one step
        that both the training's replay and the online learner of
        :mod:`selfprior_mj.habituation` take."""
        self.self_prior.update_statistics(embedded, weights)
        loss, log_prob = self._fast["self_prior_loss"](embedded, weights)
        norm = self._optimise("self_prior", loss, list(self.self_prior.parameters()))
        return loss.item(), log_prob, norm

    def _sticker_weights(self, sticker: Tensor) -> Tensor:
        """Importance weights that give sticker-episode frames ``sticker_fraction`` of the
        total (mean weight 1)."""
        fraction = self.config.self_prior.sticker_fraction
        n_sticker = sticker.sum()
        n_clean = sticker.numel() - n_sticker
        if n_sticker == 0 or n_clean == 0:
            return torch.ones_like(sticker)
        return (
            torch.where(sticker > 0, fraction / n_sticker, (1 - fraction) / n_clean)
            * sticker.numel()
        )

    def _imagination_starts(self, start: LatentState, rng: np.random.Generator) -> LatentState:
        """``actor_critic.start_states`` of the batch's posterior states (0: all), drawn by
        ``rng`` without replacement."""
        count = self.config.actor_critic.start_states or len(start.h)
        if count < len(start.h):
            index = torch.as_tensor(rng.choice(len(start.h), count, replace=False))
            start = start.index(index.to(start.h.device))
        return start

    def _actor_policy(self, state: LatentState, tau: int) -> tuple[Tensor, Tensor | None]:
        """The actor in imagination: a reparameterised sample and its log-probability (for
        the entropy term) with ``gradient = "dynamics"``; a plain sample otherwise."""
        distribution = self.actor.distribution(self.features(state))
        if self.config.actor_critic.gradient != "dynamics":
            return distribution.sample(), None
        action = distribution.rsample()
        return action, distribution.log_prob(action.clamp(-_EDGE, _EDGE))

    def _imagine_returns(self, start: LatentState) -> tuple[Imagination, Tensor, dict, Tensor]:
        """One imagination (:func:`~selfprior_mj.world_model.imagine`) from ``start`` under
        the actor, the expected free energy of each state reached (``efe``: Eq. 6,
        ``\\label{eq:preferred_prior_decomposition_in_efe}``, with the self-prior as the
        preferred prior, Eq. 7, ``\\label{eq:efe_with_self_prior}``) and its
        :math:`\\lambda`-returns :math:`G^\\lambda_t` (Eq. 21, Appendix A.2.3, unlabelled),
        bootstrapped by the slow utility. Returns ``(imagination, costs, terms, returns)``."""
        ac = self.config.actor_critic
        imagined = imagine(self.world_model.rssm.prior, start, self._actor_policy, ac.horizon)
        costs, terms = self.efe(imagined.future)
        values = self.utility_target(self.features(imagined.states))
        returns = lambda_returns(costs, values, ac.discount, ac.lambda_)
        return imagined, costs, terms, returns

    @torch.no_grad()
    def _update_return_scale(self, returns: Tensor) -> None:
        """EMA of the 5th-95th percentile range of the returns (at least 1): the actor's
        objective is normalised by it, as in DreamerV3 and the authors' later code."""
        quantiles = torch.tensor([0.05, 0.95], device=returns.device)
        low, high = torch.quantile(returns.detach().flatten(), quantiles)
        self.return_scale.lerp_(torch.clamp(high - low, min=1.0), 0.01)

    def _learn_behaviour_once(
        self, start: LatentState, rng: np.random.Generator
    ) -> dict[str, float]:
        """Appendix A.2.3 (Eq. 21): the utility :math:`g_\\psi` regresses :math:`G^\\lambda_t`
        and the actor :math:`q_\\theta` lowers it, with the action-entropy term of Eq. 4
        (``\\label{eq:efe}``). Only the actor learns from imagination: the models it imagines
        with are frozen (their parameters get no gradient; the actions' gradient flows through
        them)."""
        ac = self.config.actor_critic
        dynamics = ac.gradient == "dynamics"
        start = self._imagination_starts(start, rng)
        frozen = [self.world_model, self.self_prior, self.utility_target]
        if self.learned_cost is not None:
            frozen.append(self.learned_cost)
        with _frozen(frozen), torch.set_grad_enabled(dynamics):
            imagined, costs, terms, returns = self._fast["imagine_returns"](start)
        self._update_return_scale(returns)
        # Utility: (g(s_t) - G^lambda_t)^2 / 2 over the imagined states, targets stopped.
        features = self.features(imagined.states).detach()
        baseline = self.utility(features[:-1])
        target = returns.detach()
        utility_loss = 0.5 * (baseline - target).square().mean()
        metrics = {
            "grad_norm/utility": self._optimise(
                "utility", utility_loss, list(self.utility.parameters())
            )
        }
        # Actor: the normalised returns, less the entropy bonus.
        if dynamics:  # lower the imagined returns directly, through the model (Dreamer)
            log_prob = imagined.log_probs
            objective = (returns / self.return_scale).mean()
        else:  # the score function with the utility as baseline; rescored with a graph
            log_prob = self.actor.distribution(features[:-1]).log_prob(
                imagined.actions.clamp(-_EDGE, _EDGE)
            )
            advantage = ((target - baseline.detach()) / self.return_scale).detach()
            objective = (log_prob * advantage).mean()
        entropy = -log_prob.mean()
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

    def _optimise(self, name: str, loss: Tensor, parameters: list[Tensor]) -> float:
        if not torch.isfinite(loss):
            raise NonFiniteLoss(f"the {name} loss is {loss.item()}")
        optimiser = self.optimisers[name]
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        norm = nn.utils.clip_grad_norm_(parameters, self.config.training.grad_clip)
        optimiser.step()
        return float(norm)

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
