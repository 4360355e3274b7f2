r"""Imagination: the RSSM's prior (Eq. 13, ``\label{eq:rssm}``) rolled forward under a policy.

From start states :math:`s_0` (posterior states of real frames, or the agent's current belief),
a policy chooses :math:`a_\tau` from :math:`s_\tau` and the prior imagines
:math:`h_{\tau+1} = f(h_\tau, s_\tau, a_\tau)`, :math:`\hat s_{\tau+1} \sim p(\cdot | h_{\tau+1})`,
for :math:`\tau = 0 .. H-1`. No observation enters: this is the "imagined time" of §3.1 over
which expected free energy is summed.

One rollout serves every user: the actor-critic's training (the actor chooses and its
log-probabilities come back for the entropy term), the diagnostics (an open-loop, scripted action
sequence) and the planning diagnostic (candidate action sequences on the prior's mean).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from selfprior_mj.world_model.rssm import LatentState

__all__ = ["Imagination", "imagine", "open_loop"]

Policy = Callable[[LatentState, int], tuple[Tensor, Tensor | None]]
"""``(state, tau) -> (action, log_prob or None)``: the action taken in ``state`` at step ``tau``."""
Prior = Callable[[LatentState, Tensor], LatentState]
"""``(state, action) -> next state``: ``RSSM.prior`` (or its mode, ``sample=False``)."""


@dataclass
class Imagination:
    """An imagined trajectory of H steps from N start states."""

    states: LatentState
    """``(H + 1, N, ...)``: :math:`s_0` (the start) to :math:`s_H`."""
    actions: Tensor
    """``(H, N, A)``: :math:`a_0 .. a_{H-1}`, :math:`a_\\tau` taken in :math:`s_\\tau`."""
    log_probs: Tensor | None
    """``(H, N)``: the policy's log-probability of each action, when it reports one."""

    @property
    def future(self) -> LatentState:
        """``(H, N, ...)``: the states the actions lead to, :math:`s_1 .. s_H` (where EFE is
        scored: Eq. 21's :math:`\\mathcal G` of the state each action reaches)."""
        s = self.states
        return LatentState(s.h[1:], s.s[1:], s.mean[1:], s.std[1:])


def imagine(prior: Prior, start: LatentState, policy: Policy, horizon: int) -> Imagination:
    """Rolls ``prior`` forward ``horizon`` steps from ``start`` ``(N, ...)`` under ``policy``.

    Example:
        >>> from selfprior_mj.world_model import LatentState
        >>> move = lambda s, a: LatentState(s.h + a, s.s, s.mean, s.std)
        >>> zeros = torch.zeros(2, 1)
        >>> start = LatentState(zeros, zeros, zeros, zeros + 1)
        >>> rollout = imagine(move, start, open_loop(torch.ones(3, 2, 1)), horizon=3)
        >>> rollout.states.h[:, 0, 0].tolist(), rollout.future.h.shape[0]
        ([0.0, 1.0, 2.0, 3.0], 3)
    """
    states, actions, log_probs = [start], [], []
    state = start
    for tau in range(horizon):
        action, log_prob = policy(state, tau)
        actions.append(action)
        if log_prob is not None:
            log_probs.append(log_prob)
        state = prior(state, action)
        states.append(state)
    return Imagination(
        states=LatentState.stack(states, dim=0),
        actions=torch.stack(actions),
        log_probs=torch.stack(log_probs) if len(log_probs) == horizon else None,
    )


def open_loop(actions: Tensor | Sequence) -> Policy:
    """A policy that plays ``actions`` ``(H, N, A)`` (or ``(H, A)``, the same for every start)
    whatever the state: a scripted move imagined from a belief."""
    if not isinstance(actions, Tensor):
        actions = torch.as_tensor(np.asarray(actions, dtype=np.float32))
    actions = actions.float()

    def policy(state: LatentState, tau: int) -> tuple[Tensor, None]:
        action = actions[tau].to(state.h.device)
        if action.dim() == 1:
            action = action.expand(len(state.h), -1)
        return action, None

    return policy
