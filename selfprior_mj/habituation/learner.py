r"""A self-prior that learns in temporal order, while the agent acts.

In training, the self-prior (Eq. 14) learns from a shuffled replay with the sticker frames held
at a fixed share of its data (§4.2), so it cannot change with what the infant lives through now;
the paper names this as a limitation (§5, "Limitations and Future Directions"). The discrete
self-prior of §4.1, in contrast, counts every new observation as it comes, and that is how its
agent comes to expect a sticker that stays (Fig. 4, right; Fig. 6).

:class:`OnlineSelfPrior` is the continuous analogue: after every ``every`` steps the flow takes
one gradient step of Eq. 14 on ``batch`` frames drawn uniformly from the last ``window`` steps
the agent lived, unweighted, so a sticker weighs in the data as often as it is felt. Its
learning rate ``rate`` (:math:`\alpha_\xi`, Table 3: :math:`10^{-3}`) sets how fast the recent
past overwrites the long-term self-prior it starts from (the training's): the rate §5 says the
paper held fixed, too high giving "overreactions ... to minor changes", too low "indifference".
An online learner was chosen over a replay that forgets with a time constant because its one
parameter is that learning rate, and because its starting point, the self-prior learned over all
of training, plays the part of §5's higher level that integrates long-term experience.

The world model stays as training left it (what the infant knows of its body's dynamics does not
change when a sticker stays); the actor and utility keep learning by imagination (Eq. 21), so
the behaviour can follow the self-prior as it changes, from the recent states and, as in
training, from states of the run's replay: without the replay the actor practises only the
stretch's situations and forgets how to reach for a sticker elsewhere. With ``rate = 0`` the
self-prior is frozen and only the actor-critic learns: the control.
"""

from __future__ import annotations

import collections
from collections.abc import Callable
from dataclasses import dataclass

import dm_env
import numpy as np
import torch

from selfprior_mj.policy import Agent
from selfprior_mj.training.agent import SelfPriorAgent
from selfprior_mj.training.replay import Replay
from selfprior_mj.world_model import LatentState

__all__ = ["HabituatingAgent", "OnlineSelfPrior", "OnlineSettings"]


@dataclass(frozen=True)
class OnlineSettings:
    """How the self-prior (and the actor-critic) keep learning while the agent acts.

    Attributes:
        rate: The self-prior's learning rate :math:`\\alpha_\\xi` (Table 3: 1e-3); 0 freezes it.
        window: The recent past it learns from, in steps.
        every: Steps between updates.
        batch: Frames per self-prior update, drawn uniformly from the window.
        behaviour: The actor and utility keep learning by imagination (``actor_critic.updates``
            updates at each update step), from the window's states and, given a replay, as
            many posterior states of a replay batch, as in training.
    """

    rate: float = 1e-3
    window: int = 1000
    every: int = 10
    batch: int = 256
    behaviour: bool = True

    def __post_init__(self) -> None:
        if not (self.rate >= 0 and np.isfinite(self.rate)):
            raise ValueError(f"rate must be a finite learning rate >= 0, got {self.rate!r}")
        for name in ("window", "every", "batch"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


class OnlineSelfPrior:
    """The learner of the module docstring: :meth:`observe` each posterior state as it comes;
    every ``settings.every`` observations it updates the self-prior (and the actor-critic)."""

    def __init__(
        self,
        model: SelfPriorAgent,
        settings: OnlineSettings,
        rng: np.random.Generator,
        replay: Replay | None = None,
    ) -> None:
        self.model = model
        self.replay = replay
        self.settings = settings
        self.rng = rng
        self.states: collections.deque[LatentState] = collections.deque(maxlen=settings.window)
        self.seen = 0
        self.updates = 0
        self.efe: dict[str, list[float]] = {}
        self._unscored: list[LatentState] = []
        for group in model.optimisers["self_prior"].param_groups:
            group["lr"] = settings.rate

    def observe(self, state: LatentState) -> None:
        """Adds the posterior state of the newest observation (batch 1); updates when due."""
        state = state.detach()
        self.states.append(state)
        self._unscored.append(state)
        self.seen += 1
        if self.seen % self.settings.every == 0:
            self.update()

    @torch.no_grad()
    def score(self) -> None:
        """Appends to :attr:`efe` the EFE terms (and ``total``) of every state observed since
        the last score, under the self-prior they were lived with (it changes only at updates,
        so one batched call per update gives each step's own EFE)."""
        if not self._unscored:
            return
        total, terms = self.model.efe(LatentState.stack(self._unscored, 0).flatten())
        for name, value in {"total": total, **terms}.items():
            self.efe.setdefault(name, []).extend(value.tolist())
        self._unscored = []

    def recent(self) -> LatentState:
        """The window's states, oldest first, ``(N, ...)``."""
        return LatentState.stack(list(self.states), 0).flatten()

    def update(self) -> None:
        """Scores the steps since the last update (:meth:`score`), then one self-prior step
        (unless ``rate = 0``) and, with ``behaviour``, the actor-critic's updates."""
        self.score()
        s = self.settings
        states = self.recent()
        with torch.enable_grad():
            if s.rate > 0:
                pick = self.rng.choice(
                    len(states.h), size=min(s.batch, len(states.h)), replace=False
                )
                index = torch.as_tensor(np.sort(pick), device=states.h.device)
                with torch.no_grad():
                    embedded = self.model.self_prior_input(states.index(index))
                self.model.fit_self_prior(
                    embedded, torch.ones(len(embedded), device=embedded.device)
                )
            if s.behaviour:
                self.model.learn_behaviour(self._starts(states), self.rng)
        self.updates += 1

    def _starts(self, recent: LatentState) -> LatentState:
        """The actor-critic's imagination starts: the window's states and, with a replay, the
        posterior states of a replay batch of the training's size, in equal numbers (the
        window's drawn without replacement), so that what the actor learned for stickers
        elsewhere is rehearsed as the self-prior changes."""
        if self.replay is None:
            return recent
        t = self.model.config.training
        replayed = self.model.posterior_states(self.replay.sample(t.batch, t.length, self.rng))
        replayed = replayed.flatten()
        n = min(len(recent.h), len(replayed.h))
        pick = torch.as_tensor(
            np.sort(self.rng.choice(len(recent.h), size=n, replace=False)),
            device=recent.h.device,
        )
        return LatentState.cat([recent.index(pick), replayed])


class HabituatingAgent(Agent):
    """An :class:`~selfprior_mj.policy.Agent` whose self-prior keeps learning from what it lives
    (:class:`OnlineSelfPrior`) as it goes. It acts with actions sampled from q(a|s), as in
    training (``deterministic``: the mean), or, given a ``babbler``, lets the babbler act and
    only filters what it feels (§4.1's adaptation phase is motor babbling). Its EFE per step is
    in ``learner.efe`` (call ``learner.score()`` after the last step), not in
    ``expected_free_energy``."""

    def __init__(
        self,
        model: SelfPriorAgent,
        settings: OnlineSettings,
        seed: int,
        deterministic: bool = False,
        babbler: Callable[[dm_env.TimeStep], np.ndarray] | None = None,
        replay: Replay | None = None,
    ) -> None:
        super().__init__(model, deterministic=deterministic, track_efe=False, seed=seed)
        self.learner = OnlineSelfPrior(model, settings, np.random.default_rng(seed), replay)
        self.babbler = babbler

    def act(self, time_step: dm_env.TimeStep) -> np.ndarray:
        if self.babbler is None:
            action = super().act(time_step)
        else:
            if time_step.first():
                self.reset()
            _, self._state = self._step(time_step)
            action = np.asarray(self.babbler(time_step), dtype=np.float64)
            self._prev_action = torch.as_tensor(action, dtype=torch.float32, device=self._device)[
                None
            ]
        self.learner.observe(self._state)
        return action
