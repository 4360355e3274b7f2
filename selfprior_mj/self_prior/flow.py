r"""The self-prior :math:`\tilde p_\xi(o)` (§3.2, Eq. 14): a zuko neural spline flow.

**Representation.** The flow models the world model's *embedded observation*
:math:`\hat o_t = \mathrm{Linear}([h_t, s_t])` — the likelihood's 64-d embedding of
:math:`o_t` (Appendix A.2.2), which carries touch and proprioception together (the paper's
multimodal self-prior). It is trained on :math:`\hat o_t` of real replay frames (posterior
states, gradients stopped) and evaluated in imagination on :math:`\hat o_t` of imagined (prior)
states: one function, so the density seen in training is the one used for planning. The
encoder's own embedding would not do: imagination has no observation to encode.

**Standardisation.** zuko's splines act on [-5, 5] and are the identity outside, so each feature
is standardised by running statistics of the training data and softly bounded,
:math:`x = 4.5 \tanh(z / 4.5)` with :math:`z = (\hat o - \mu) / \sigma`. The density is that of
``x``; rankings of observations and EFE differences are unaffected by the constant Jacobian of
the affine part. The soft bound's Jacobian is not added, so a feature's surprise saturates
beyond :math:`|z| \approx 4.5`; adding it (:math:`\sum \log \mathrm{sech}^2(z / 4.5)`) barely
changes how trained runs rank sticker frames, which are not outliers feature by feature
(``docs/experiments.md#figures-moved-out-of-code-comments``), so it is left out.

**Data.** Frames from sticker episodes make up ``sticker_fraction`` (5%) of the training
distribution, by importance weights on each batch's frames (§4.2).
"""

from __future__ import annotations

import torch
import zuko
from torch import Tensor, nn

from selfprior_mj.config import SelfPriorConfig

__all__ = ["SelfPrior"]

_BOUND = 4.5
_CHUNK = 4096


class SelfPrior(nn.Module):
    """Neural spline flow over standardised embedded observations.

    Example:
        >>> prior = SelfPrior(SelfPriorConfig(transforms=1, hidden=16), features=4)
        >>> x = torch.randn(100, 4)
        >>> prior.update_statistics(x)
        >>> prior.log_prob(x).shape
        torch.Size([100])
    """

    def __init__(self, config: SelfPriorConfig, features: int, momentum: float = 0.01) -> None:
        super().__init__()
        self.flow = zuko.flows.NSF(
            features, transforms=config.transforms, hidden_features=(config.hidden, config.hidden)
        )
        self.momentum = momentum
        self.register_buffer("mean", torch.zeros(features))
        self.register_buffer("var", torch.ones(features))
        self.register_buffer("initialised", torch.tensor(False))

    @torch.no_grad()
    def update_statistics(self, x: Tensor, weights: Tensor | None = None) -> None:
        """Running (weighted) mean and variance of the features, per feature."""
        x = x.reshape(-1, x.shape[-1])
        w = torch.ones(len(x), device=x.device) if weights is None else weights.reshape(-1)
        w = w / w.sum()
        mean = (w[:, None] * x).sum(0)
        var = (w[:, None] * (x - mean).square()).sum(0)
        if not bool(self.initialised):
            self.mean.copy_(mean)
            self.var.copy_(var)
            self.initialised.fill_(True)
        else:
            self.mean.lerp_(mean, self.momentum)
            self.var.lerp_(var, self.momentum)

    def standardise(self, x: Tensor) -> Tensor:
        z = (x - self.mean) / (self.var.sqrt() + 1e-6)
        return _BOUND * torch.tanh(z / _BOUND)

    def log_prob(self, x: Tensor) -> Tensor:
        """:math:`\\log \\tilde p(x)` for ``(..., features)``, evaluated in chunks (the flow's cost
        grows faster than its batch)."""
        shape = x.shape[:-1]
        flat = self.standardise(x.reshape(-1, x.shape[-1]))
        distribution = self.flow()
        parts = [distribution.log_prob(chunk) for chunk in flat.split(_CHUNK)]
        return torch.cat(parts).reshape(shape)

    def loss(self, x: Tensor, weights: Tensor) -> tuple[Tensor, Tensor]:
        """Eq. 14: weighted negative log-likelihood of the (detached) features; also returns the
        per-row log-densities (detached) for logging."""
        log_prob = self.log_prob(x.detach())
        return -(weights * log_prob).sum() / weights.sum(), log_prob.detach()
