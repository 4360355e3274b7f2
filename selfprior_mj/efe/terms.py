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
- ``privileged`` (pipeline validation only): a learned head's prediction of the true hand-sticker
  distance in cm while a sticker is on (0 without one).
"""

from __future__ import annotations

from typing import Protocol

import torch
from torch import Tensor
from torch.distributions import Normal, kl_divergence

from selfprior_mj.config import EFEConfig
from selfprior_mj.self_prior import SelfPrior
from selfprior_mj.world_model import LatentState, WorldModel

__all__ = ["ExpectedFreeEnergy", "PreferredPrior"]


class PreferredPrior(Protocol):
    """A fixed preferred distribution over observations (the extrinsic term)."""

    def log_prob(self, tactile: Tensor, proprioception: Tensor) -> Tensor:
        """Log-density of decoded observations: ``tactile (..., U, V)``, normalised
        ``proprioception (..., n)`` -> ``(...)``."""
        ...


class ExpectedFreeEnergy:
    """Computes the weighted EFE terms of imagined states.

    Arguments:
        config: Term weights.
        world_model: For embedded and decoded observations and the posterior.
        self_prior: The learned density.
        preferred_prior: Required when ``config.extrinsic > 0``.
        privileged_head: Required when ``config.privileged_reward``.
    """

    def __init__(
        self,
        config: EFEConfig,
        world_model: WorldModel,
        self_prior: SelfPrior,
        preferred_prior: PreferredPrior | None = None,
        privileged_head: torch.nn.Module | None = None,
        modalities: str = "touch+proprioception",
    ) -> None:
        if config.extrinsic > 0 and preferred_prior is None:
            raise ValueError("efe.extrinsic > 0 needs a preferred_prior (a fixed distribution)")
        if config.privileged_reward and privileged_head is None:
            raise ValueError("efe.privileged_reward needs the privileged head")
        self.config = config
        self.world_model = world_model
        self.self_prior = self_prior
        self.preferred_prior = preferred_prior
        self.privileged_head = privileged_head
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
            tactile, proprioception = self.world_model.decoder(embedding)
            terms["extrinsic"] = -self.preferred_prior.log_prob(tactile, proprioception)
        if config.information_gain > 0:
            mean, std = rssm.posterior(state.h, embedding)
            terms["information_gain"] = -kl_divergence(Normal(mean, std), state.distribution).sum(
                -1
            )
        if config.privileged_reward:
            terms["privileged"] = self.privileged_head(torch.cat([state.h, state.s], -1)).squeeze(
                -1
            )
        return terms

    def weights(self) -> dict[str, float]:
        c = self.config
        return {
            "self_prior": c.self_prior,
            "extrinsic": c.extrinsic,
            "information_gain": c.information_gain,
            "privileged": 1.0 if c.privileged_reward else 0.0,
        }

    def __call__(self, state: LatentState) -> tuple[Tensor, dict[str, Tensor]]:
        """Total weighted EFE and its terms."""
        terms = self.terms(state)
        weights = self.weights()
        total = sum(weights[name] * value for name, value in terms.items())
        if not terms:
            raise ValueError("every EFE term has weight 0: the agent would have no drive at all")
        return total, terms
