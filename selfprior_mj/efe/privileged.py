r"""The privileged distance cost: pipeline validation only, never a result.

The paper's agent reaches for the sticker because the self-prior finds a touched skin without it
more familiar (Eq. 7, the self-prior as the preferred prior of the EFE, Eq. 6). Whether it does
depends on every stage at once: the world model, the flow, imagination and the actor. To test
the learning pipeline apart from the self-prior, this cost replaces it by a quantity the agent
must plainly learn to lower: the true distance from the hand to the sticker, in cm, while a
sticker is on, and 0 without one (so removing the sticker ends the cost, as it ends the
self-prior's surprise, and a hand hiding the sticker does not look like "no sticker" to the
learned head). A run of it that does not learn to reach has a defect in the pipeline.

The distance is the task's evaluation-only state (``info["hand_to_sticker_distance"]``), which
no other part of the agent sees; the paper's agent never has it. So a run of this cost
(``efe.privileged_reward``, the ``privileged`` preset) validates the pipeline and shows nothing
about the paper's claims.

:class:`PrivilegedDistance` is one :class:`~selfprior_mj.efe.terms.LearnedCost`, and everything
about it lives here: the rest of the code handles any learned cost alike (collection records
its :meth:`~PrivilegedDistance.target` per step, the replay carries it, the agent trains the
head with the world model and freezes it in imagination, the EFE adds its term and the planner
uses it by name). :func:`learned_cost_for` is how ``efe.privileged_reward`` selects it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import torch
from torch import Tensor, nn

from selfprior_mj.config import EFEConfig
from selfprior_mj.world_model import LatentState

__all__ = ["PrivilegedDistance", "learned_cost_for"]


class PrivilegedDistance(nn.Sequential):
    """A head that regresses the true hand-sticker distance (cm, 0 without a sticker) from the
    latent state ``[h, s]``, and whose prediction is the EFE term ``privileged``.

    Pipeline validation only (see the module's docstring). An MLP (one hidden layer of 200 ELU
    units) registered in the agent as ``privileged_head``, the name its parameters have in
    every checkpoint of this cost.

    Arguments:
        latent_size: Size of ``[h, s]`` (``rssm.deterministic + rssm.state_size``).
    """

    name = "privileged"
    module_name = "privileged_head"

    def __init__(self, latent_size: int) -> None:
        super().__init__(nn.Linear(latent_size, 200), nn.ELU(), nn.Linear(200, 1))

    def target(self, info: Mapping[str, Any]) -> float:
        """The distance in cm while a sticker is on, else 0, from the task's ``info``."""
        distance = info["hand_to_sticker_distance"]
        return 0.0 if math.isnan(distance) else 100.0 * distance

    def cost(self, state: LatentState) -> Tensor:
        """The predicted distance of ``state``: shape of its batch dims."""
        return self(torch.cat([state.h, state.s], -1)).squeeze(-1)

    def loss(self, state: LatentState, target: Tensor) -> Tensor:
        """Mean squared error of :meth:`cost` on posterior states against their ``target``."""
        return (self.cost(state) - target).square().mean()


def learned_cost_for(config: EFEConfig, latent_size: int) -> PrivilegedDistance | None:
    """The learned cost ``config`` selects: :class:`PrivilegedDistance` with
    ``efe.privileged_reward``, none otherwise (the paper's EFE has none)."""
    return PrivilegedDistance(latent_size) if config.privileged_reward else None
