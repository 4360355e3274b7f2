r"""The habituation protocol: the continuous analogue of §4.1's adaptation phase (Figs. 4 and 6).

In §4.1 the discrete agent babbles for 20,000 steps with a sticker that stays at position 3; its
self-prior comes to expect the touch there, and afterwards it still reaches for a sticker at
position 1 but no longer for one at position 3 (Fig. 6). Here, after training:

1. **Before.** ``trials`` test episodes with the sticker at the *familiar* place and as many at a
   *novel* one (evaluation seeds, the sticker on at ``attach_step``; the agent acts with its mean
   action and learns nothing): reach, time to touch, removal, the EFE when the sticker appears.
2. **The stretch.** One long episode of ``stretch`` steps: the caregiver attaches the sticker at
   the familiar place at ``first_attach`` and again, at the same place, ``reattach_after`` steps
   after each removal, while the self-prior learns in temporal order at its rate (and the
   actor-critic by imagination; :mod:`selfprior_mj.habituation.learner`). The training babbler
   acts (``behaviour = "babbler"``, as in §4.1's adaptation phase), or the agent itself with
   sampled actions (``"agent"``). Every ``record_every`` steps the self-prior scores fixed sets
   of the agent's own sensations, filtered from babbling before the stretch (a visible sticker
   at the familiar place, at the novel place and at eight places along the arm, and a clean
   arm): the continuous Fig. 4 (right). Every ``check_every`` steps, ``check_trials`` test
   episodes per place with the model as it is then: the habituation curve.
3. **After.** The test episodes of step 1 again, on the same seeds, with the self-prior and the
   actor as the stretch left them.

The claim it tests: the drive to remove a sticker at the familiar place fades (removal and reach
at the familiar place fall, the time to touch grows), and reaching for a sticker at the novel
place stays. The *habituation time* is the first check at which the agent removes the sticker at
the familiar place in at most half of its test episodes (``None``: at no check).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from tqdm.auto import tqdm

from selfprior_mj import tasks
from selfprior_mj.babbling import UniformBabbling
from selfprior_mj.evaluation.episode import EpisodeTrace, evaluation_env, run_episode
from selfprior_mj.evaluation.protocol import episode_metrics
from selfprior_mj.habituation.learner import HabituatingAgent, OnlineSettings
from selfprior_mj.policy import Agent
from selfprior_mj.probes.diagnostics import babbling_states
from selfprior_mj.run_dir import RunDir
from selfprior_mj.seeds import evaluation_env_seed
from selfprior_mj.training.agent import SelfPriorAgent
from selfprior_mj.training.replay import Episode, Replay
from selfprior_mj.world_model import LatentState

__all__ = [
    "HabituationConfig",
    "attachments",
    "default_places",
    "habituation_time",
    "load_replay",
    "profile_places",
    "run_habituation",
]

PROBE_TYPES = {
    "sticker": ("sticker/no_touch", "sticker/touch_elsewhere"),
    "clean": ("clean/no_touch", "clean/touch"),
}
"""The frame types (:data:`~selfprior_mj.probes.diagnostics.FRAME_TYPES`) of a probe set: a
sticker the hand does not cover, or no sticker."""


@dataclass(frozen=True)
class HabituationConfig:
    """The protocol's settings (all recorded with its result).

    Attributes:
        familiar: The familiar place, ``(along, across)`` in metres in grid coordinates;
            ``None``: :func:`default_places`.
        novel: The novel place, likewise.
        stretch: Steps of the stretch with the sticker at the familiar place.
        first_attach: Step of the stretch at which the sticker first goes on.
        reattach_after: Steps after each removal at which it goes on again.
        trials: Test episodes per place, before and after (evaluation seeds ``0..trials-1``).
        attach_step: Test episodes: the step the sticker goes on.
        episode_length: Test episodes: their length.
        reach_window: Touch and removal count within this many steps of an attachment.
        probe_episodes: Babbling episodes per probe set.
        probe_length: Steps of each.
        record_every: Steps of the stretch between scores of the probe sets.
        behaviour: Who acts in the stretch: ``babbler``, the run's training babbler, as in
            §4.1's adaptation phase (the sticker is felt with the hand anywhere), or ``agent``,
            the agent itself with sampled actions (it lives with the sticker as it acts).
        check_every: Steps of the stretch between checks: ``check_trials`` test episodes per
            place with the model as it is then (learning paused), the habituation curve.
        check_trials: Test episodes per place at each check (evaluation seeds from 0).
        online: How the self-prior and the actor-critic learn during the stretch.
        seed: Seed of the stretch (its environment, its sampled actions, its updates).
    """

    familiar: tuple[float, float] | None = None
    novel: tuple[float, float] | None = None
    stretch: int = 3000
    first_attach: int = 100
    reattach_after: int = 25
    trials: int = 8
    attach_step: int = 100
    episode_length: int = 500
    reach_window: int = 400
    probe_episodes: int = 4
    probe_length: int = 250
    record_every: int = 100
    behaviour: Literal["babbler", "agent"] = "babbler"
    check_every: int = 500
    check_trials: int = 4
    online: OnlineSettings = field(default_factory=OnlineSettings)
    seed: int = 0

    def __post_init__(self) -> None:
        for name in (
            "stretch",
            "reattach_after",
            "trials",
            "episode_length",
            "reach_window",
            "probe_episodes",
            "probe_length",
            "record_every",
            "check_every",
            "check_trials",
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if self.behaviour not in ("babbler", "agent"):
            raise ValueError(f"behaviour must be 'babbler' or 'agent', got {self.behaviour!r}")
        if not 0 <= self.first_attach < self.stretch:
            raise ValueError(f"first_attach must lie in [0, stretch), got {self.first_attach}")
        if not 0 <= self.attach_step < self.episode_length:
            raise ValueError(
                f"attach_step must lie in [0, episode_length), got {self.attach_step}"
            )


def profile_places(task: str, places: int = 8) -> list[tuple[float, float]]:
    """Places along the centre line of a task's skin, ``places`` evenly spaced (m, grid
    coordinates): where the self-prior's expectation of a sticker is profiled (the continuous
    Fig. 4, right, whose discrete self-prior is a probability of touch per position)."""
    grid = tasks.load(task).physics.tactile_grid
    along, across = (float(x) for x in grid.size)
    return [((i + 0.5) * along / places, 0.5 * across) for i in range(places)]


def load_replay(run_dir: str | Path, episodes: int) -> Replay:
    """The last ``episodes`` episodes a run collected (its ``episodes/`` folder)."""
    files = sorted(RunDir(run_dir).episodes.glob("*.npz"))[-episodes:]
    if not files:
        raise FileNotFoundError(f"{run_dir} has no collected episodes to replay")
    replay = Replay(episodes)
    for path in files:
        replay.add(Episode.load(path))
    return replay


def default_places(task: str) -> tuple[tuple[float, float], tuple[float, float]]:
    """The familiar and the novel place of a task's skin: the third and the sixth of the eight
    :func:`profile_places` (on the paper's 80 mm grid, 25 mm and 55 mm along it, centred across)."""
    profile = profile_places(task)
    return profile[2], profile[5]


def attachments(trace: EpisodeTrace, reach_window: int) -> list[dict]:
    """Every attachment of a (long) episode: ``step`` it went on, ``time_to_touch`` and
    ``time_to_removal`` (steps after it, within ``reach_window``; ``None``: not), the EFE at the
    first observation showing it (``efe``, ``None`` without one) and ``log_prob``, the mean
    :math:`\\log \\tilde p` of the agent's sensations while it stayed on (from the EFE's
    self-prior term, the self-prior as it was at each step)."""
    on = trace.attached
    starts = np.flatnonzero(on & ~np.concatenate([[False], on[:-1]]))
    total = trace.efe.get("total")
    surprise = trace.efe.get("self_prior")
    out = []
    for i, start in enumerate(starts):
        end = starts[i + 1] if i + 1 < len(starts) else len(on)
        segment = EpisodeTrace(
            seed=trace.seed,
            attach_step=int(start),
            reach_distance=trace.reach_distance,
            hand=trace.hand[:end],
            sticker=trace.sticker[:end],
            attached=on[:end],
            distance=trace.distance[:end],
            on_grid=trace.on_grid[:end],
        )
        outcome = segment.outcome(reach_window)
        stays = np.flatnonzero(on[start:end]) + start
        out.append(
            {
                "step": int(start),
                "time_to_touch": outcome["reached_at"],
                "time_to_removal": outcome["removed_at"],
                "efe": _finite(total[start]) if total is not None else None,
                "log_prob": (
                    _finite(-np.nanmean(surprise[stays])) if surprise is not None else None
                ),
            }
        )
    return out


HABITUATED = 0.5
"""The removal rate at the familiar place at or below which the drive counts as gone."""


def habituation_time(checks: list[dict], fraction: float = HABITUATED) -> int | None:
    """Step of the stretch at the first check at which the agent removes the sticker at the
    familiar place in at most ``fraction`` of its test episodes (``None``: at no check)."""
    for check in checks:
        removed = [e["removed"] for e in check["familiar"]]
        if removed and np.mean(removed) <= fraction:
            return check["step"]
    return None


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@torch.no_grad()
def _probe_sets(
    model: SelfPriorAgent,
    task: str,
    places: dict[str, tuple[float, float] | None],
    config: HabituationConfig,
    babbling_bias: tuple[float, ...] | None,
) -> dict[str, LatentState]:
    """The posterior states of each probe set: babbling with a sticker at each of ``places``
    (a visible sticker only), and ``None``: a clean arm."""
    out = {}
    for name, place in places.items():
        types = PROBE_TYPES["clean" if place is None else "sticker"]
        by_type = babbling_states(
            model,
            task,
            range(config.probe_episodes),
            episode_length=config.probe_length,
            attach_step=None if place is None else 0,
            babbling_bias=babbling_bias,
            sticker_position=place,
        )
        kept = [by_type[t] for t in types if t in by_type]
        if not kept:
            raise RuntimeError(f"babbling gave no frame of the probe set {name!r} ({types})")
        out[name] = LatentState.cat(kept)
    return out


@torch.no_grad()
def _score(model: SelfPriorAgent, probes: dict[str, LatentState]) -> dict[str, float]:
    return {name: float(model.self_prior_log_prob(s).mean()) for name, s in probes.items()}


class _Recording(Agent):
    """An :class:`~selfprior_mj.policy.Agent` that keeps its posterior state after each step, so
    that the EFE of a whole episode is one batched call afterwards (:func:`_with_efe`)."""

    def __init__(self, model: SelfPriorAgent) -> None:
        super().__init__(model, deterministic=True, track_efe=False)
        self.states: list[LatentState] = []

    def act(self, time_step) -> np.ndarray:
        action = super().act(time_step)
        self.states.append(self._state)
        return action


@torch.no_grad()
def _with_efe(trace: EpisodeTrace, model: SelfPriorAgent, states: list[LatentState]) -> None:
    """Fills ``trace.efe`` as :func:`~selfprior_mj.evaluation.episode.run_episode` does for an
    agent that tracks it (NaN at the last observation, which no action follows)."""
    total, terms = model.efe(LatentState.stack(states, 0).flatten())
    trace.efe = {
        name: np.append(value.cpu().numpy().astype(float), math.nan)
        for name, value in {"total": total, **terms}.items()
    }


def _tests(
    model: SelfPriorAgent,
    task: str,
    places: dict[str, tuple[float, float]],
    config: HabituationConfig,
    progress: bool,
    label: str,
    trials: int,
) -> dict[str, list[dict]]:
    """``trials`` test episodes per place with the model as it is (it learns nothing here)."""
    out = {}
    for name in ("familiar", "novel"):
        episodes = []
        for k in tqdm(range(trials), desc=f"{label}: {name}", disable=not progress, leave=False):
            env = evaluation_env(
                task, k, config.attach_step, config.episode_length, sticker_position=places[name]
            )
            agent = _Recording(model)
            trace = run_episode(env, agent.act, k)
            _with_efe(trace, model, agent.states)
            metrics = episode_metrics(trace, config.reach_window)
            metrics["efe_at_attach"] = _finite(trace.efe["total"][trace.attach_step])
            episodes.append(metrics)
        out[name] = episodes
    return out


def run_habituation(
    model: SelfPriorAgent,
    task: str,
    config: HabituationConfig,
    babbling_bias: tuple[float, ...] | None = None,
    progress: bool = True,
    replay: Replay | None = None,
) -> dict:
    """Runs the protocol of the module docstring on ``model`` (which it changes: load a fresh
    copy for each run) and returns its record: the config, the places, the tests before and
    after, every attachment of the stretch, the probe scores over time and the habituation
    time. ``replay`` (:func:`load_replay`): the run's replay, which the actor-critic keeps
    imagining from as in training."""
    torch.manual_seed(config.seed)
    default = default_places(task)
    places = {
        "familiar": tuple(config.familiar or default[0]),
        "novel": tuple(config.novel or default[1]),
    }
    profile = profile_places(task)
    probes = _probe_sets(
        model,
        task,
        {**places, "clean": None, **{f"profile/{i}": p for i, p in enumerate(profile)}},
        config,
        babbling_bias,
    )
    before = _tests(model, task, places, config, progress, "before", config.trials)
    env = tasks.load(
        task,
        seed=evaluation_env_seed(10_000 + config.seed),
        attach_step=config.first_attach,
        episode_length=config.stretch,
        sticker_position=places["familiar"],
        reattach_after=config.reattach_after,
    )
    babbler = None
    if config.behaviour == "babbler":
        babbler = UniformBabbling(
            env.action_spec(), evaluation_env_seed(20_000 + config.seed), babbling_bias
        )
    agent = HabituatingAgent(
        model, config.online, seed=config.seed, babbler=babbler, replay=replay
    )
    curve = {"step": [0], **{name: [v] for name, v in _score(model, probes).items()}}
    checks = [{"step": 0, **_tests(model, task, places, config, False, "", config.check_trials)}]
    bar = tqdm(total=config.stretch, desc="stretch", unit="step", disable=not progress)

    def act(time_step):
        action = agent.act(time_step)
        bar.update(1)
        seen = agent.learner.seen
        if seen % config.record_every == 0:
            curve["step"].append(seen)
            for name, value in _score(model, probes).items():
                curve[name].append(value)
        if seen % config.check_every == 0:
            check = _tests(model, task, places, config, False, "", config.check_trials)
            checks.append({"step": seen, **check})
        return action

    trace = run_episode(env, act, 10_000 + config.seed)
    bar.close()
    agent.learner.score()
    trace.efe = {name: np.append(v, math.nan) for name, v in agent.learner.efe.items()}
    after = _tests(model, task, places, config, progress, "after", config.trials)
    events = attachments(trace, config.reach_window)
    return {
        "task": task,
        "config": dataclasses.asdict(config),
        "places": {name: list(p) for name, p in places.items()},
        "profile_places": [list(p) for p in profile],
        "probe_frames": {name: len(s.h) for name, s in probes.items()},
        "before": before,
        "after": after,
        "stretch": {
            "attachments": events,
            "updates": agent.learner.updates,
            "on_grid": float(trace.on_grid[1:].mean()),
            "sticker_on": float(trace.attached.mean()),
        },
        "self_prior": curve,
        "checks": checks,
        "replay_episodes": 0 if replay is None else len(replay),
        "habituation_time": habituation_time(checks),
    }
