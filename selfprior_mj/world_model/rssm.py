r"""The RSSM of §3.2 (Eq. 13) and Appendix A.2.2, trained by Eq. 20
(``\label{eq:continuous_free_energy}``; equation numbers: ``docs/equations.md``).

- Deterministic state: :math:`h_t = f_\phi(h_{t-1}, s_{t-1}, a_{t-1})`: a linear layer (+ ELU)
  encodes :math:`[s_{t-1}, a_{t-1}]`, a GRU cell takes it with :math:`h_{t-1}`.
- Stochastic prior :math:`p_\phi(\hat s_t | h_t)` and posterior :math:`q_\phi(s_t | h_t, o_t)`:
  MLPs (one hidden layer of 200, ELU) to a diagonal Gaussian (the paper's), or to independent
  one-hot groups with straight-through samples (DreamerV3's, ``RSSMConfig.latent``).
- Likelihood :math:`p_\phi(o_t | h_t, s_t)`: a linear layer maps :math:`[h_t, s_t]` to the
  embedded observation :math:`\hat o_t`, which the decoders turn into tactile and proprioceptive
  means: Gaussians of standard deviation ``tactile_std`` for each taxel (of every skin patch) and
  ``proprioception_std`` for the normalised joint positions.

Pairing: the action fed with observation :math:`o_t` is :math:`a_{t-1}`, the action that led to
it (replay stores it that way; zero at an episode's first step, where the state also restarts).

Eq. 20 with free nats and KL scale: :math:`\mathcal F = \beta \max(D_{KL}[q \| p], n_{free}) -
\mathbb E_q[\log p(o|h,s)]`, the KL clamped per step or over the batch
(``RSSMConfig.free_nats_over``; :func:`free_nats`), its gradient optionally balanced between
prior and posterior (``RSSMConfig.kl_balance``; plain by default).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn
from torch.distributions import Normal, kl_divergence

from selfprior_mj.config import EncoderConfig, RSSMConfig
from selfprior_mj.encoder import Decoder, Encoder, Skin

__all__ = ["RSSM", "LatentState", "WorldModel"]


@dataclass
class LatentState:
    """``h`` (deterministic), ``s`` (stochastic sample), and the ``mean``/``std`` of s: a
    Gaussian's parameters, or for a categorical state the class probabilities (the mean of the
    one-hot ``s``, which define its distribution) and the one-hot's std, ``sqrt(p (1 - p))``."""

    h: Tensor
    s: Tensor
    mean: Tensor
    std: Tensor

    def features(self, inputs: str = "full") -> Tensor:
        """What the actor and utility see: ``s`` or ``[h, s]``."""
        return self.s if inputs == "stochastic" else torch.cat([self.h, self.s], -1)

    def detach(self) -> LatentState:
        return LatentState(self.h.detach(), self.s.detach(), self.mean.detach(), self.std.detach())

    @staticmethod
    def stack(states: list[LatentState], dim: int = 1) -> LatentState:
        return LatentState(
            *(torch.stack([getattr(x, k) for x in states], dim) for k in ("h", "s", "mean", "std"))
        )

    @staticmethod
    def cat(states: list[LatentState], dim: int = 0) -> LatentState:
        """Joins states along an existing dimension (the batch, by default)."""
        return LatentState(
            *(torch.cat([getattr(x, k) for x in states], dim) for k in ("h", "s", "mean", "std"))
        )

    def flatten(self) -> LatentState:
        """Merges all leading dimensions."""
        return LatentState(
            *(
                getattr(self, k).reshape(-1, getattr(self, k).shape[-1])
                for k in ("h", "s", "mean", "std")
            )
        )

    def index(self, idx: Tensor) -> LatentState:
        return LatentState(self.h[idx], self.s[idx], self.mean[idx], self.std[idx])


class RSSM(nn.Module):
    """Recurrent state-space model over embeddings and actions."""

    def __init__(self, config: RSSMConfig, embedding: int, n_actions: int) -> None:
        super().__init__()
        self.config = config
        d, z, hidden = config.deterministic, config.state_size, config.hidden
        params = 2 * z if config.latent == "gaussian" else z
        self.input = nn.Sequential(nn.Linear(z + n_actions, hidden), nn.ELU())
        self.gru = nn.GRUCell(hidden, d)
        self.prior_net = nn.Sequential(nn.Linear(d, hidden), nn.ELU(), nn.Linear(hidden, params))
        self.posterior_net = nn.Sequential(
            nn.Linear(d + embedding, hidden), nn.ELU(), nn.Linear(hidden, params)
        )
        self.likelihood = nn.Linear(d + z, embedding)

    def initial(self, batch: int, device: torch.device | str = "cpu") -> LatentState:
        d, z = self.config.deterministic, self.config.state_size
        zeros = torch.zeros(batch, z, device=device)
        return LatentState(
            torch.zeros(batch, d, device=device), zeros, zeros, torch.ones_like(zeros)
        )

    def _statistics(self, params: Tensor) -> tuple[Tensor, Tensor]:
        """A network's output as the ``mean``/``std`` of :class:`LatentState`."""
        config = self.config
        if config.latent == "gaussian":
            mean, raw = params.chunk(2, -1)
            return mean, nn.functional.softplus(raw) + config.min_std
        logits = params.unflatten(-1, (config.stochastic, config.classes))
        probs = (1 - config.unimix) * logits.softmax(-1) + config.unimix / config.classes
        probs = probs.flatten(-2)
        return probs, (probs * (1 - probs)).sqrt()

    def _sample(self, mean: Tensor, std: Tensor) -> Tensor:
        """A sample of s: reparameterised for a Gaussian; for a categorical state one class per
        group, one-hot, with the probabilities' gradient passed straight through."""
        if self.config.latent == "gaussian":
            return mean + std * torch.randn_like(std)
        probs = mean.unflatten(-1, (self.config.stochastic, self.config.classes))
        index = torch.multinomial(probs.reshape(-1, self.config.classes), 1)
        one_hot = nn.functional.one_hot(index.view(probs.shape[:-1]), self.config.classes)
        return (one_hot.to(probs.dtype) + probs - probs.detach()).flatten(-2)

    def _mode(self, mean: Tensor) -> Tensor:
        """The most probable s: a Gaussian's mean; for a categorical state each group's most
        probable class, one-hot. A state that acts or imagines without sampling stays on the
        one-hot states the networks were trained on, where the class probabilities themselves
        (a categorical state's ``mean``) would be a point between them."""
        if self.config.latent == "gaussian":
            return mean
        probs = mean.unflatten(-1, (self.config.stochastic, self.config.classes))
        one_hot = nn.functional.one_hot(probs.argmax(-1), self.config.classes)
        return one_hot.to(probs.dtype).flatten(-2)

    def kl(self, posterior: LatentState, prior: LatentState) -> Tensor:
        """:math:`D_{KL}[q(s_t) \\| p(s_t)]` per step, summed over the state's dimensions (or
        groups): the KL of Eq. 20."""
        if self.config.latent == "gaussian":
            return kl_divergence(
                Normal(posterior.mean, posterior.std), Normal(prior.mean, prior.std)
            ).sum(-1)
        shape = (self.config.stochastic, self.config.classes)
        p, q = posterior.mean.unflatten(-1, shape), prior.mean.unflatten(-1, shape)
        return (p * (p.log() - q.log())).sum((-2, -1))

    def prior(self, state: LatentState, action: Tensor, sample: bool = True) -> LatentState:
        """One imagined step of Eq. 13 (``\\label{eq:rssm}``): :math:`h_t = f(h_{t-1}, s_{t-1},
        a_{t-1})`, :math:`\\hat s_t \\sim p(\\cdot|h_t)` (``sample=False``: its mode, a Gaussian's mean)."""
        h = self.gru(self.input(torch.cat([state.s, action], -1)), state.h)
        mean, std = self._statistics(self.prior_net(h))
        s = self._sample(mean, std) if sample else self._mode(mean)
        return LatentState(h, s, mean, std)

    def posterior(self, h: Tensor, embedding: Tensor) -> tuple[Tensor, Tensor]:
        """Mean and std of :math:`q(s_t | h_t, o_t)`."""
        return self._statistics(self.posterior_net(torch.cat([h, embedding], -1)))

    def filter_step(
        self,
        state: LatentState,
        prev_action: Tensor,
        embedding: Tensor,
        is_first: Tensor,
        deterministic: bool = False,
    ) -> tuple[LatentState, LatentState]:
        """One filtering step of Eq. 13: the prior from the last state and the action that led
        to :math:`o_t`, then the posterior :math:`q(s_t | h_t, o_t)` from the embedding; the
        state restarts from zeros where ``is_first``. Returns ``(posterior, prior)``; the
        posterior's ``s`` is a sample, or its mode with ``deterministic`` (:meth:`_mode`). The
        one filter step of training (:meth:`observe`) and acting (``SelfPriorAgent.step``).
        """
        keep = (~is_first).float()[:, None]
        state = LatentState(state.h * keep, state.s * keep, state.mean, state.std)
        prior = self.prior(state, prev_action * keep)
        mean, std = self.posterior(prior.h, embedding)
        sample = self._mode(mean) if deterministic else self._sample(mean, std)
        return LatentState(prior.h, sample, mean, std), prior

    def observe(
        self,
        embeddings: Tensor,
        prev_actions: Tensor,
        is_first: Tensor,
        start: LatentState | None = None,
    ) -> tuple[LatentState, LatentState]:
        """Filters a batch of sequences: returns posterior and prior states, each ``(B, T, ...)``.

        Arguments:
            embeddings: ``(B, T, E)``, the embedded :math:`o_t`.
            prev_actions: ``(B, T, A)``, :math:`a_{t-1}` for each :math:`o_t`.
            is_first: ``(B, T)`` bool, where an episode starts (the state restarts there).
        """
        batch, steps = embeddings.shape[:2]
        state = self.initial(batch, embeddings.device) if start is None else start
        posteriors, priors = [], []
        for t in range(steps):
            state, prior = self.filter_step(
                state, prev_actions[:, t], embeddings[:, t], is_first[:, t]
            )
            posteriors.append(state)
            priors.append(prior)
        return LatentState.stack(posteriors), LatentState.stack(priors)

    def predicted_embedding(self, state: LatentState) -> Tensor:
        """The likelihood's embedded observation :math:`\\hat o_t` from :math:`[h_t, s_t]`."""
        return self.likelihood(torch.cat([state.h, state.s], -1))


def _balanced(
    rssm: RSSM, posterior: LatentState, prior: LatentState, kl: Tensor, balance: float
) -> Tensor:
    """``kl``'s value with its gradient shared ``2 * balance`` to the prior and ``2 * (1 -
    balance)`` to the posterior (``balance = 0.5``: ``kl`` itself)."""
    if balance == 0.5:
        return kl
    to_prior = rssm.kl(posterior.detach(), prior)
    to_posterior = rssm.kl(posterior, prior.detach())
    return 2 * balance * to_prior + 2 * (1 - balance) * to_posterior - kl.detach()


def _gaussian_nll(mean: Tensor, target: Tensor, std: float, dims: tuple[int, ...]) -> Tensor:
    """One modality's Gaussian negative log-likelihood per frame under a fixed ``std``: Eq. 20's
    reconstruction term without its constants (0.5 log 2 pi and log std per dimension)."""
    return 0.5 * ((mean - target) / std).square().sum(dims)


def free_nats(kl: Tensor, nats: float, over: str) -> Tensor:
    """The KL term of Eq. 20 under free nats, averaged: ``over="step"`` clamps each step's KL
    at ``nats`` before the mean (a step under it has no gradient), ``over="batch"`` clamps the
    mean (every step has a gradient while the mean is above ``nats``).

    >>> kl = torch.tensor([1.0, 5.0])
    >>> float(free_nats(kl, 2.0, "step")), float(free_nats(kl, 2.0, "batch"))
    (3.5, 3.0)
    """
    if over == "step":
        return torch.clamp(kl, min=nats).mean()
    if over == "batch":
        return torch.clamp(kl.mean(), min=nats)
    raise ValueError(f"free nats over {over!r}: step or batch")


class WorldModel(nn.Module):
    """Encoder, RSSM and decoders, with the loss of Eq. 20.

    Arguments:
        encoder_config: The embedding's layers.
        rssm_config: The RSSM's sizes and loss.
        patches: Taxels ``(along, across)`` per skin patch (the observation's names); a bare
            ``(along, across)`` is the one patch ``tactile``.
        n_joints: Size of proprioception.
        n_actions: Size of an action.
    """

    def __init__(
        self,
        encoder_config: EncoderConfig,
        rssm_config: RSSMConfig,
        patches: dict[str, tuple[int, int]] | tuple[int, int],
        n_joints: int,
        n_actions: int,
    ) -> None:
        super().__init__()
        self.encoder = Encoder(encoder_config, patches, n_joints)
        self.decoder = Decoder(encoder_config, patches, n_joints)
        self.rssm = RSSM(rssm_config, encoder_config.embedding, n_actions)
        self.config = rssm_config

    @property
    def patches(self) -> tuple[str, ...]:
        """The skin patches' observation names, in the encoder's order."""
        return tuple(self.encoder.patches)

    def decode(self, state: LatentState) -> tuple[dict[str, Tensor], Tensor]:
        """The skin (one image per patch) and (normalised) proprioception means of
        :math:`p(o | h, s)`."""
        return self.decoder(self.rssm.predicted_embedding(state))

    def embed(self, batch: dict[str, Tensor]) -> Tensor:
        """The embedded observations :math:`o_t` of a batch holding each patch under its name
        and the normalised ``proprioception``."""
        return self.encoder(self.skin(batch), batch["proprioception"])

    def skin(self, batch: dict[str, Tensor]) -> Skin:
        """A batch's (or an observation's) skin patches."""
        return {patch: batch[patch] for patch in self.patches}

    def self_prior_input(self, state: LatentState, modalities: str) -> Tensor:
        r"""What the self-prior models for a latent state, the same function on posterior
        states (training, Eq. 14) and imagined ones (EFE):

        - ``touch+proprioception`` (the paper's multimodal self-prior): the embedded
          observation :math:`\hat o_t` itself;
        - ``touch`` / ``proprioception``: the encoder's embedding of that modality's decoded
          mean alone (the ablation of §4.2: a self-prior that cannot see where the hand is).
        """
        embedded = self.rssm.predicted_embedding(state)
        if modalities == "touch+proprioception":
            return embedded
        skin, proprioception = self.decoder(embedded)
        if modalities == "touch":
            return self.encoder.embed_touch(skin)
        if modalities == "proprioception":
            return self.encoder.proprioception(proprioception)
        raise ValueError(f"unknown self-prior modalities {modalities!r}")

    def loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, Tensor], LatentState]:
        """Eq. 20 on a batch (each patch under its name, normalised ``proprioception``,
        ``prev_action``, ``is_first``); returns the loss, its named terms and the posterior
        states."""
        embeddings = self.embed(batch)
        posterior, prior = self.rssm.observe(embeddings, batch["prev_action"], batch["is_first"])
        skin, proprioception = self.decode(posterior)
        tactile_nll = sum(  # every patch's taxels: one image on the one-patch bodies
            _gaussian_nll(skin[patch], batch[patch], self.config.tactile_std, (-2, -1))
            for patch in self.patches
        )
        proprio_nll = _gaussian_nll(
            proprioception, batch["proprioception"], self.config.proprioception_std, (-1,)
        )
        kl = self.rssm.kl(posterior, prior)
        kl_loss = self.config.kl_scale * free_nats(
            _balanced(self.rssm, posterior, prior, kl, self.config.kl_balance),
            self.config.free_nats,
            self.config.free_nats_over,
        )
        loss = (tactile_nll + proprio_nll).mean() + kl_loss
        terms = {
            "tactile_nll": tactile_nll.mean(),
            "proprioception_nll": proprio_nll.mean(),
            "kl": kl.mean(),
        }
        return loss, terms, posterior
