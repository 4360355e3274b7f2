r"""Expected free energy of imagined states, Eq. 6 with the self-prior split out:

.. math::
    \mathcal G \approx -\underbrace{\mathbb E[\log \tilde p(o^E)]}_{\text{extrinsic}}
    -\underbrace{\mathbb E[\log \tilde p(o^I)]}_{\text{self-prior}}
    -\underbrace{\mathbb E[D_{KL}[q(s|o) \| q(s)]]}_{\text{information gain}}
    - \mathcal H'

Each term is a named component with a weight (``EFEConfig``); a weight of 0 skips its
computation. The action-entropy term belongs to the policy and is applied in the actor's loss.

- ``self_prior``: :math:`-\log \tilde p_\xi(\hat o)` of the imagined state's embedded observation
  (or of one modality's, ``SelfPriorConfig.modalities``).
- ``extrinsic``: :math:`-\log \tilde p(o)` under a fixed :class:`PreferredPrior` the user passes,
  evaluated on the decoded observation means.
- ``information_gain``: :math:`-D_{KL}[q(s | h, \hat o) \| p(s | h)]`, the posterior the model would
  form from its own predicted observation against its prior.
- a :class:`LearnedCost`'s term, under its own name, weight 1: a cost the agent learns beside
  its world model from a per-step target that collection reads from the task. The paper's EFE
  has none; the one there is, ``privileged``, is pipeline validation only
  (:mod:`selfprior_mj.efe.privileged`).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any, Protocol

from torch import Tensor, nn

from selfprior_mj.config import EFEConfig
from selfprior_mj.self_prior import SelfPrior
from selfprior_mj.world_model import LatentState, WorldModel

__all__ = ["ExpectedFreeEnergy", "LearnedCost", "PreferredPrior"]


class PreferredPrior(Protocol):
    """A fixed preferred distribution over observations (the extrinsic term)."""

    def log_prob(self, skin: Mapping[str, Tensor], proprioception: Tensor) -> Tensor:
        """Log-density of decoded observations: a skin (each patch ``(..., U, V)`` under its
        observation name, ``tactile`` on the bodies with one), normalised ``proprioception
        (..., n)`` -> ``(...)``."""
        ...


class LearnedCost(Protocol):
    """A cost learned beside the world model, which the EFE adds as a term of its own.

    An ``nn.Module`` with three parts: what it reads from the task at each collected step
    (:meth:`target`; the replay carries it as the episode's ``cost_target``), its loss on
    posterior states against those targets (:meth:`loss`; the agent adds it to the world
    model's and steps both with one optimiser, the states' gradients stopped, so the cost never
    shapes the latent space), and its cost of an imagined state (:meth:`cost`; frozen in
    imagination, as the world model is).
    """

    name: str
    """The EFE term's name (and the planner's cost name); not one of the built-in terms'."""
    module_name: str
    """The name of its module in the agent, which its checkpoint keys begin with."""

    def target(self, info: Mapping[str, Any]) -> float:
        """The step's regression target from the task's ``info`` (``task.info(physics)``)."""
        ...

    def loss(self, state: LatentState, target: Tensor) -> Tensor:
        """Scalar loss of posterior ``state`` ``(B, L)`` against ``target (B, L)``."""
        ...

    def cost(self, state: LatentState) -> Tensor:
        """The cost of ``state``: shape of its batch dims."""
        ...

    def parameters(self, recurse: bool = True) -> Iterator[nn.Parameter]: ...


_BUILT_IN = ("self_prior", "extrinsic", "information_gain")
"""The EFE's own terms, in the order they are computed and summed."""


class ExpectedFreeEnergy:
    """Computes the weighted EFE terms of imagined states.

    Arguments:
        config: Term weights.
        world_model: For embedded and decoded observations and the posterior.
        self_prior: The learned density.
        preferred_prior: Required when ``config.extrinsic > 0``.
        learned_cost: A :class:`LearnedCost` whose term is added (after the others), if any.
    """

    def __init__(
        self,
        config: EFEConfig,
        world_model: WorldModel,
        self_prior: SelfPrior,
        preferred_prior: PreferredPrior | None = None,
        learned_cost: LearnedCost | None = None,
        modalities: str = "touch+proprioception",
    ) -> None:
        if config.extrinsic > 0 and preferred_prior is None:
            raise ValueError("efe.extrinsic > 0 needs a preferred_prior (a fixed distribution)")
        if learned_cost is not None and learned_cost.name in _BUILT_IN:
            raise ValueError(f"a learned cost cannot take a built-in term's name: {_BUILT_IN}")
        self.config = config
        self.world_model = world_model
        self.self_prior = self_prior
        self.preferred_prior = preferred_prior
        self.learned_cost = learned_cost
        self.modalities = modalities

    def self_prior_input(self, state: LatentState) -> Tensor:
        """What the self-prior scores for ``state``: ``WorldModel.self_prior_input`` with the
        run's ``modalities``, the one definition that the flow's training
        data and every score of it share."""
        return self.world_model.self_prior_input(state, self.modalities)

    def self_prior_log_prob(self, state: LatentState) -> Tensor:
        """:math:`\\log \\tilde p(\\hat o)` of ``state`` under the self-prior (Eq. 14's density)."""
        return self.self_prior.log_prob(self.self_prior_input(state))

    def terms(self, state: LatentState) -> dict[str, Tensor]:
        """Each active term (unweighted), shape of the state's batch dims."""
        config, rssm = self.config, self.world_model.rssm
        embedding = rssm.predicted_embedding(state)
        terms: dict[str, Tensor] = {}
        if config.self_prior > 0:
            terms["self_prior"] = -self.self_prior_log_prob(state)
        if config.extrinsic > 0:
            skin, proprioception = self.world_model.decoder(embedding)
            terms["extrinsic"] = -self.preferred_prior.log_prob(skin, proprioception)
        if config.information_gain > 0:
            mean, std = rssm.posterior(state.h, embedding)
            terms["information_gain"] = -rssm.kl(LatentState(state.h, state.s, mean, std), state)
        if self.learned_cost is not None:
            terms[self.learned_cost.name] = self.learned_cost.cost(state)
        return terms

    def weights(self) -> dict[str, float]:
        c = self.config
        return {
            "self_prior": c.self_prior,
            "extrinsic": c.extrinsic,
            "information_gain": c.information_gain,
        } | ({self.learned_cost.name: 1.0} if self.learned_cost is not None else {})

    def __call__(self, state: LatentState) -> tuple[Tensor, dict[str, Tensor]]:
        """Total weighted EFE and its terms."""
        terms = self.terms(state)
        weights = self.weights()
        total = sum(weights[name] * value for name, value in terms.items())
        if not terms:
            raise ValueError("every EFE term has weight 0: the agent would have no drive at all")
        return total, terms
