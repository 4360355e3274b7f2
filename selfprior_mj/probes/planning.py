r"""Planning on the learned world model, without the actor: a pipeline diagnostic.

Random-shooting model-predictive control: from the agent's current posterior state, ``sequences``
action sequences of ``horizon`` steps (half of them constant, half uniform at every step) are
imagined with the prior's mean, each scored by the summed cost of the states it reaches (the
self-prior's :math:`-\log \tilde p(\hat o)`, or the run's learned cost by its name, e.g. the
pipeline-validation preset's ``privileged``), and the first action of the best is taken.

If this planner reaches the sticker and the trained actor does not, the world model and the cost
are good enough and the actor-critic is what fails; if the planner fails too, look at the model.
It is a diagnostic for the experimenter, never the agent of the paper (whose policy is the
amortised actor of Appendix A.2.3).
"""

from __future__ import annotations

from collections.abc import Callable

import dm_env
import numpy as np
import torch
from torch import Tensor

from selfprior_mj.training.agent import SelfPriorAgent
from selfprior_mj.world_model import LatentState, imagine, open_loop

__all__ = ["mpc_policy", "plan_first_action"]


def _cost_of(model: SelfPriorAgent, cost: str) -> Callable[[LatentState], Tensor]:
    """The cost called ``cost``: ``self_prior``, or the name of the run's learned cost
    (:class:`~selfprior_mj.efe.LearnedCost`)."""
    learned = model.learned_cost
    if learned is not None and cost == learned.name:
        return learned.cost
    if cost == "self_prior":
        return lambda s: -model.self_prior_log_prob(s)
    names = ["self_prior"] + ([learned.name] if learned is not None else [])
    raise ValueError(f"cost must be one this run has, {names}, got {cost!r}")


@torch.no_grad()
def plan_first_action(
    prior: Callable[[LatentState, Tensor], LatentState],
    cost: Callable[[LatentState], Tensor],
    state: LatentState,
    n_actions: int,
    sequences: int = 128,
    horizon: int = 10,
    generator: torch.Generator | None = None,
) -> Tensor:
    """The first action ``(n_actions,)`` of the cheapest imagined sequence from ``state`` (batch 1).

    Example:
        >>> from selfprior_mj.world_model import LatentState, imagine, open_loop
        >>> move = lambda s, a: LatentState(s.h + 0.1 * a, s.s, s.mean, s.std)
        >>> to_target = lambda s: (s.h - torch.tensor([1.0, -1.0])).norm(dim=-1)
        >>> start = LatentState(torch.zeros(1, 2), torch.zeros(1, 1), torch.zeros(1, 1), torch.ones(1, 1))
        >>> g = torch.Generator().manual_seed(0)
        >>> a = plan_first_action(move, to_target, start, 2, generator=g)
        >>> bool(a[0] > 0.5 and a[1] < -0.5)
        True
    """
    actions = torch.rand(sequences, horizon, n_actions, generator=generator) * 2 - 1
    half = sequences // 2
    actions[:half] = actions[:half, :1].expand(-1, horizon, -1)
    start = LatentState(
        *(x.expand(sequences, -1) for x in (state.h, state.mean, state.mean, state.std))
    )

    def mean_prior(s: LatentState, a: Tensor) -> LatentState:
        s = prior(s, a)
        return LatentState(s.h, s.mean, s.mean, s.std)  # the prior's mean: no sampling noise

    imagined = imagine(mean_prior, start, open_loop(actions.transpose(0, 1)), horizon)
    total = cost(imagined.future).sum(0)
    return actions[total.argmin(), 0]


def mpc_policy(
    model: SelfPriorAgent, cost: str = "self_prior", sequences: int = 128, horizon: int = 10
):
    """``make_policy`` for the evaluation protocol (:mod:`selfprior_mj.evaluation`): the agent
    filters observations as usual and plans each action on its world model."""
    model.eval()
    cost_fn = _cost_of(model, cost)

    def make(env: dm_env.Environment, k: int) -> Callable[[dm_env.TimeStep], np.ndarray]:
        generator = torch.Generator().manual_seed(k)
        memory = {"state": model.initial_state(1), "action": torch.zeros(1, model.n_actions)}

        @torch.no_grad()
        def act(time_step: dm_env.TimeStep) -> np.ndarray:
            _, state = model.step_one(
                memory["state"], memory["action"], time_step.observation, time_step.first()
            )
            action = plan_first_action(
                model.world_model.rssm.prior,
                cost_fn,
                state,
                model.n_actions,
                sequences,
                horizon,
                generator,
            )
            memory["state"], memory["action"] = state, action[None]
            return action.numpy().astype(np.float64)

        return act

    return make
