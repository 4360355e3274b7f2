"""A trained agent as a policy of the task: ``reset()``, ``act(time_step) -> action``.

The agent filters each observation into its posterior state (Eq. 13) and acts with the policy
network's action for it (Appendix A.2.3); :class:`Agent` also reports the expected free energy
(Eq. 6) of the state it is in, which the evaluation protocol records step by step (Fig. 8b).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import dm_env
import numpy as np
import torch

from selfprior_mj.seeds import evaluation_env_seed
from selfprior_mj.training.agent import SelfPriorAgent
from selfprior_mj.training.loop import load_checkpoint
from selfprior_mj.world_model import LatentState

__all__ = ["Agent", "agent_policy", "load_agent"]


class Agent:
    """A trained agent acting in a dm_env task: ``reset()``, ``act(time_step) -> action``.

    After each ``act``, ``expected_free_energy`` holds the EFE terms (and ``total``) of the
    agent's current state, as it would score it in imagination (``track_efe=False`` skips this
    for speed: the self-prior is most of the cost of a step).

    ``deterministic``: act with the mean action of q(a|s) from the posterior mean; otherwise
    sample both, as the agent does in training (Appendix A.2.3: the policy network outputs
    Gaussian parameters "and samples from this distribution"). ``seed`` makes the samples
    reproducible: they come from the agent's own random stream, which ``reset()`` restarts, and
    leave torch's global one alone.
    """

    def __init__(
        self,
        model: SelfPriorAgent,
        deterministic: bool = True,
        track_efe: bool = True,
        seed: int | None = None,
    ) -> None:
        self.model = model.eval()
        self.deterministic = deterministic
        self.track_efe = track_efe
        self.seed = seed
        self.expected_free_energy: dict[str, float] = {}
        self.reset()

    def reset(self) -> None:
        self._device = self.model.proprio_low.device
        self._state: LatentState = self.model.initial_state(1)
        self._prev_action = torch.zeros(1, self.model.n_actions, device=self._device)
        self._rng_state = None
        if self.seed is not None and not self.deterministic:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(self.seed)
                self._rng_state = torch.get_rng_state()

    def _step(self, time_step: dm_env.TimeStep) -> tuple[torch.Tensor, LatentState]:
        def step():
            return self.model.step_one(
                self._state,
                self._prev_action,
                time_step.observation,
                time_step.first(),
                self.deterministic,
            )

        if self._rng_state is None:
            return step()
        with torch.random.fork_rng(devices=[]):
            torch.set_rng_state(self._rng_state)
            out = step()
            self._rng_state = torch.get_rng_state()
        return out

    def act(self, time_step: dm_env.TimeStep) -> np.ndarray:
        if time_step.first():
            self.reset()
        action, self._state = self._step(time_step)
        if self.track_efe:
            with torch.no_grad():
                total, terms = self.model.efe(self._state)
            self.expected_free_energy = {"total": float(total[0])} | {
                name: float(value[0]) for name, value in terms.items()
            }
        self._prev_action = action
        return action[0].cpu().numpy().astype(np.float64)


def load_agent(path: str | Path, deterministic: bool = True) -> Agent:
    """Loads a trained agent from a run directory (or its ``checkpoint.pt``)."""
    path = Path(path)
    run_dir = path.parent if path.is_file() else path
    _, model, _ = load_checkpoint(run_dir)
    return Agent(model, deterministic)


def agent_policy(model: SelfPriorAgent, deterministic: bool = True, track_efe: bool = False):
    """``make_policy(env, k)`` for the evaluation protocol from a trained model (``track_efe``: record
    the agent's EFE at every step, at about four times the cost of acting). Sampled actions
    (``deterministic=False``) are seeded by the evaluation seed: a rerun gives the same episode."""

    def make(env: dm_env.Environment, k: int) -> Callable[[dm_env.TimeStep], np.ndarray]:
        return Agent(model, deterministic, track_efe=track_efe, seed=evaluation_env_seed(k)).act

    return make
