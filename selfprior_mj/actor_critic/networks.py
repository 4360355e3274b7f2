r"""Actor and utility networks and the lambda-return of Appendix A.2.3.

.. math::
    G^\lambda_t = \mathcal G(s_{t+1}) + \gamma \big((1 - \lambda)\, g(s_{t+1}) +
    \lambda G^\lambda_{t+1}\big), \qquad G^\lambda_H = g(s_H)

with costs :math:`\mathcal G` of the states the actions lead to (the paper writes
:math:`\mathcal G(s_t)` for the state reached at step t; here the index of the *action*). The
utility regresses :math:`G^\lambda`; the actor minimises it, by default through the imagined
trajectory (``actor_critic.gradient = "dynamics"``: backpropagation through the frozen world model
and self-prior, as Dreamer does for continuous actions), or by the score function with the
utility as baseline (``"reinforce"``). Both are in ``SelfPriorAgent._behaviour``.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn
from torch.distributions import Independent, Normal, TransformedDistribution
from torch.distributions.transforms import TanhTransform

__all__ = ["Actor", "Utility", "lambda_returns"]


def _mlp(inputs: int, hidden: int, layers: int, outputs: int) -> nn.Sequential:
    modules: list[nn.Module] = []
    size = inputs
    for _ in range(layers):
        modules += [nn.Linear(size, hidden), nn.ELU()]
        size = hidden
    modules.append(nn.Linear(size, outputs))
    return nn.Sequential(*modules)


def lambda_returns(costs: Tensor, values: Tensor, discount: float, lambda_: float) -> Tensor:
    """:math:`G^\\lambda_t` for ``t = 0 .. H-1``.

    Arguments:
        costs: ``(H, ...)``, the EFE of the state each action leads to, :math:`\\mathcal G(s_{t+1})`.
        values: ``(H + 1, ...)``, :math:`g(s_0) .. g(s_H)`.

    Example:
        >>> lambda_returns(torch.tensor([1.0, 1.0]), torch.tensor([0.0, 0.0, 10.0]), 0.5, 1.0)
        tensor([4., 6.])
    """
    if values.shape[0] != costs.shape[0] + 1:
        raise ValueError(f"values need one more step than costs: {values.shape} vs {costs.shape}")
    returns = []
    next_return = values[-1]
    for t in reversed(range(costs.shape[0])):
        next_return = costs[t] + discount * ((1 - lambda_) * values[t + 1] + lambda_ * next_return)
        returns.append(next_return)
    return torch.stack(returns[::-1])


class Actor(nn.Module):
    r""":math:`q_\theta(a|s)`: a tanh-squashed diagonal Gaussian in [-1, 1]^n.

    As in Dreamer, the pre-squash mean is softly bounded, ``5 tanh(m / 5)``, so that it cannot run
    off to where the squash has no gradient; the standard deviation starts near ``init_std`` and
    is floored at ``min_std``.
    """

    def __init__(
        self,
        inputs: int,
        n_actions: int,
        hidden: int,
        layers: int,
        min_std: float = 0.1,
        init_std: float = 1.0,
    ) -> None:
        super().__init__()
        self.net = _mlp(inputs, hidden, layers, 2 * n_actions)
        self.min_std = min_std
        self.raw_init_std = math.log(math.expm1(init_std - min_std))

    def distribution(self, features: Tensor) -> TransformedDistribution:
        mean, raw = self.net(features).chunk(2, -1)
        mean = 5.0 * torch.tanh(mean / 5.0)
        std = nn.functional.softplus(raw + self.raw_init_std) + self.min_std
        base = Independent(Normal(mean, std), 1)
        return TransformedDistribution(base, [TanhTransform(cache_size=1)])

    def forward(self, features: Tensor, deterministic: bool = False) -> Tensor:
        distribution = self.distribution(features)
        if deterministic:
            return torch.tanh(distribution.base_dist.mean)
        return distribution.sample()


class Utility(nn.Module):
    """:math:`g_\\psi(s)`: expected future EFE (a cost)."""

    def __init__(self, inputs: int, hidden: int, layers: int) -> None:
        super().__init__()
        self.net = _mlp(inputs, hidden, layers, 1)

    def forward(self, features: Tensor) -> Tensor:
        return self.net(features).squeeze(-1)
