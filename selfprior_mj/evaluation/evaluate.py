r"""Trained agents as policies of the task, and the reaching protocol of issue 4 / Fig. 8.

An evaluation episode has no sticker for its first ``attach_step`` steps; then the caregiver
attaches one at a random place. It *reaches* when the hand-sticker 3-D distance first drops to
the reach distance (10 mm) within ``reach_window`` steps of attachment, and *removes* it when
the task removes it (10 consecutive steps in reach) in that window. Env seeds of evaluation are
never those of training (training uses ``seed * 1000 + i``; evaluation ``10**6 + k``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import dm_env
import numpy as np
import torch

from selfprior_mj import tasks
from selfprior_mj.babbling import UniformBabbling, training_babbler
from selfprior_mj.config import TrainingConfig
from selfprior_mj.training.agent import SelfPriorAgent
from selfprior_mj.world_model import LatentState

__all__ = [
    "EVAL_SEED_BASE",
    "Agent",
    "EpisodeTrace",
    "agent_policy",
    "babbler_policy",
    "evaluate_policy",
    "evaluation_env",
    "home_spread_mm",
    "lattice_step_towards",
    "load_agent",
    "random_policy",
    "rest_groups",
    "run_episode",
    "scripted_reach",
]

EVAL_SEED_BASE = 10**6


class Agent:
    """A trained agent acting in a dm_env task: ``reset()``, ``act(time_step) -> action``.

    After each ``act``, ``expected_free_energy`` holds the EFE terms (and ``total``) of the
    agent's current state, as it would score it in imagination (``track_efe=False`` skips this
    for speed: the self-prior is most of the cost of a step).

    ``deterministic``: act with the mean action of q(a|s) from the posterior mean; otherwise
    sample both, as the agent does in training (Appendix A.3: the policy network outputs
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
    from selfprior_mj.training.loop import load_checkpoint

    path = Path(path)
    run_dir = path.parent if path.is_file() else path
    _, model, _ = load_checkpoint(run_dir)
    return Agent(model, deterministic)


@dataclass
class EpisodeTrace:
    """One evaluation episode, step by step; index ``t`` is the observation after ``t`` steps.

    Everything but ``efe`` comes from the task's evaluation-only state
    (``env.task.info(env.physics)``), never from what the agent saw.

    Attributes:
        seed: Evaluation seed ``k`` (the environment's seed is ``EVAL_SEED_BASE + k``).
        attach_step: When the caregiver attaches the sticker (``None``: never).
        reach_distance: Hand and sticker touch at or below this 3-D centre distance (m).
        hand: ``(T + 1, 3)`` hand centre ``(u, v, w)`` in grid coordinates (m).
        sticker: ``(T + 1, 2)`` sticker centre ``(u, v)`` (m), NaN while there is none.
        attached: ``(T + 1,)`` whether a sticker is on the skin.
        distance: ``(T + 1,)`` 3-D hand-sticker distance (m), NaN while there is none.
        on_grid: ``(T + 1,)`` whether the hand centre is over the grid.
        efe: The policy's expected free energy after it acted on observation ``t``, ``total``
            and per term, each ``(T + 1,)`` (NaN at the last observation, which no action
            follows); empty for policies that do not score EFE (the random baseline).
        tactile: ``(T + 1, along, across)`` uint8 frames (``round(255 * touch)``), or ``None``.
        touching: ``(T + 1,)`` whether the hand touches the skin (any taxel it presses), or
            ``None`` for traces saved before it was recorded.
    """

    seed: int
    attach_step: int | None
    reach_distance: float
    hand: np.ndarray
    sticker: np.ndarray
    attached: np.ndarray
    distance: np.ndarray
    on_grid: np.ndarray
    efe: dict[str, np.ndarray] = field(default_factory=dict)
    tactile: np.ndarray | None = None
    touching: np.ndarray | None = None

    @property
    def steps(self) -> int:
        """Steps taken (``T``)."""
        return len(self.attached) - 1

    def outcome(self, reach_window: int) -> dict:
        """When the hand first touched the sticker and when it came off, in steps after
        attachment, counting only ``0 < t - attach_step <= reach_window`` (``None``: never).

        Touch: the 3-D distance is at most :attr:`reach_distance` (or the sticker came off at
        that step). Removal: the sticker was on at ``t - 1`` and is gone at ``t``.
        """
        if self.attach_step is None:
            return {"reached_at": None, "removed_at": None}
        since, window, touch, removed = self._touches(reach_window)
        return {
            "reached_at": _first(since, window & touch),
            "removed_at": _first(since, window & removed),
        }

    def _touches(self, reach_window: int) -> tuple[np.ndarray, ...]:
        """Per observation: steps since attachment, whether it is in the window, whether the
        hand touches the sticker there (in reach, or the sticker came off at that step) and
        whether the sticker came off."""
        since = np.arange(len(self.attached)) - self.attach_step
        window = (since > 0) & (since <= reach_window)
        removed = np.zeros_like(self.attached)
        removed[1:] = self.attached[:-1] & ~self.attached[1:]
        with np.errstate(invalid="ignore"):
            touch = (self.distance <= self.reach_distance) | removed
        return since, window, touch, removed

    def contact(self, reach_window: int) -> dict:
        """How the hand moved about the sticker in the same window as :meth:`outcome` (for
        telling why a sticker stayed on; evaluation only).

        - ``closest_mm``: the smallest 3-D hand-sticker distance (mm; ``None`` with no sticker);
        - ``longest_in_reach``: the longest run of consecutive steps touching the sticker as
          :meth:`outcome` counts them (a removal's run is the task's ``removal_steps``, 10);
        - ``reversals``: the share of steps whose in-plane hand displacement turns back on the
          previous one (both over 0.5 mm and more than 120 degrees apart). A hand that dithers
          back and forth, in reach on one step and out on the next, scores near 1; uniform
          random babbling about 1/3; a hand that keeps still or moves smoothly near 0.
        """
        if self.attach_step is None:
            return {"closest_mm": None, "longest_in_reach": 0, "reversals": None}
        _, window, touch, _ = self._touches(reach_window)
        distance = np.where(window, self.distance, np.nan)
        closest = float(np.nanmin(distance)) if np.isfinite(distance).any() else None
        longest = run = 0
        for inside in window & touch:
            run = run + 1 if inside else 0
            longest = max(longest, run)
        step = np.diff(self.hand[:, :2], axis=0)  # step[t - 1]: the move into observation t
        length = np.linalg.norm(step, axis=1)
        moved = (length[1:] > 5e-4) & (length[:-1] > 5e-4)
        with np.errstate(invalid="ignore", divide="ignore"):
            cosine = (step[1:] * step[:-1]).sum(1) / (length[1:] * length[:-1])
        turned = moved & (cosine < -0.5)
        counted = window[2:]
        return {
            "closest_mm": None if closest is None else 1000 * closest,
            "longest_in_reach": int(longest),
            "reversals": float(turned[counted].mean()) if counted.any() else None,
        }

    def places(self, reach_window: int) -> dict:
        """Where the hand rests (evaluation only): ``hand_at_attach_mm``, its in-plane position
        ``(u, v)`` in mm when the sticker goes on, and ``hand_at_end_mm``, where it is at the end
        of the window of :meth:`outcome` (or of the episode). A trained actor brings the hand to
        the same place before every attachment, and episodes that never reach tend to end in one
        or two places whatever the sticker's (:func:`rest_groups`)."""
        if self.attach_step is None:
            return {"hand_at_attach_mm": None, "hand_at_end_mm": None}
        end = min(self.attach_step + reach_window, self.steps)
        return {
            "hand_at_attach_mm": (1000 * self.hand[self.attach_step, :2]).tolist(),
            "hand_at_end_mm": (1000 * self.hand[end, :2]).tolist(),
        }


def rest_groups(points_mm: Sequence[Sequence[float]], radius_mm: float = 6.0) -> list[int]:
    """Sizes of groups of in-plane positions (mm), largest first: the first point left starts a
    group and takes every point left within ``radius_mm`` of it, until none is left.

    >>> rest_groups([(50, 9), (49, 8), (10, 14), (51, 10)])
    [3, 1]
    """
    left = [np.asarray(p, dtype=float) for p in points_mm]
    sizes = []
    while left:
        near = [bool(np.linalg.norm(p - left[0]) <= radius_mm) for p in left]
        sizes.append(sum(near))
        left = [p for p, n in zip(left, near, strict=True) if not n]
    return sorted(sizes, reverse=True)


def home_spread_mm(points_mm: Sequence[Sequence[float]]) -> float:
    """Median distance (mm) of in-plane positions from their median position: how closely the
    hand comes back to one place (uniform babbling ~33 mm at attachment on the 16 seeds)."""
    points = np.asarray(points_mm, dtype=float).reshape(-1, 2)
    if not len(points):
        return math.nan
    return float(np.median(np.linalg.norm(points - np.median(points, axis=0), axis=1)))


def _first(since: np.ndarray, mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(since[hits[0]]) if len(hits) else None


def _efe_source(policy: Callable) -> Callable[[], dict[str, float]] | None:
    """Where a policy keeps its EFE after acting: an :class:`Agent` or its bound ``act``."""
    owner = (
        policy if hasattr(policy, "expected_free_energy") else getattr(policy, "__self__", None)
    )
    if owner is None or not hasattr(owner, "expected_free_energy"):
        return None
    return lambda: owner.expected_free_energy


def run_episode(
    env: dm_env.Environment,
    policy: Callable[[dm_env.TimeStep], np.ndarray],
    seed: int = 0,
    record_tactile: bool = False,
) -> EpisodeTrace:
    """Runs one episode from ``reset`` and records it step by step (see :class:`EpisodeTrace`).

    A policy that keeps ``expected_free_energy`` (an :class:`Agent`, or its ``act``) has it read
    after every action; which terms appear is whatever it reports.
    """
    task = env.task
    efe_of = _efe_source(policy)
    time_step = env.reset()
    hand, sticker, attached, distance, on_grid, touching, tactile = [], [], [], [], [], [], []
    scores: list[dict[str, float]] = []
    while True:
        info = task.info(env.physics)
        hand.append(info["hand_position"])
        sticker.append(info["sticker_position"] or (math.nan, math.nan))
        attached.append(info["sticker_attached"])
        distance.append(info["hand_to_sticker_distance"])
        on_grid.append(info["hand_on_grid"])
        touching.append(info["hand_touching"])
        if record_tactile:
            tactile.append(np.rint(255 * time_step.observation["tactile"]).astype(np.uint8))
        if time_step.last():
            break
        action = policy(time_step)
        if efe_of is not None:
            scores.append(dict(efe_of()))
        time_step = env.step(action)
    names = dict.fromkeys(name for score in scores for name in score)
    efe = {
        name: np.asarray([*(score.get(name, math.nan) for score in scores), math.nan])
        for name in names
    }
    return EpisodeTrace(
        seed=seed,
        attach_step=task.attach_step,
        reach_distance=task.reach_distance(env.physics),
        hand=np.asarray(hand, dtype=float),
        sticker=np.asarray(sticker, dtype=float),
        attached=np.asarray(attached, dtype=bool),
        distance=np.asarray(distance, dtype=float),
        on_grid=np.asarray(on_grid, dtype=bool),
        efe=efe,
        tactile=np.stack(tactile) if record_tactile else None,
        touching=np.asarray(touching, dtype=bool),
    )


def evaluation_env(
    task: str = "sticker_reach",
    k: int = 0,
    attach_step: int = 100,
    episode_length: int = 500,
    phantom: bool = False,
) -> dm_env.Environment:
    """The environment of evaluation seed ``k`` (env seed ``EVAL_SEED_BASE + k``); with
    ``phantom`` the caregiver attaches an unfelt, invisible sticker at the same time and place
    (:class:`~selfprior_mj.tasks.StickerReach`)."""
    return tasks.load(
        task,
        seed=EVAL_SEED_BASE + k,
        attach_step=attach_step,
        episode_length=episode_length,
        phantom=phantom,
    )


def evaluate_policy(
    make_policy: Callable[[dm_env.Environment, int], Callable[[dm_env.TimeStep], np.ndarray]],
    task: str = "sticker_reach",
    seeds: list[int] | range = range(16),
    attach_step: int = 100,
    episode_length: int = 500,
    reach_window: int = 400,
) -> dict:
    """Runs one evaluation episode per seed; returns per-episode records and rates.

    Each record has ``seed``, ``reached_at``, ``removed_at`` (steps after attachment, see
    :meth:`EpisodeTrace.outcome`), ``closest_mm``, ``longest_in_reach`` and ``reversals`` (see
    :meth:`EpisodeTrace.contact`), ``hand_at_attach_mm`` and ``hand_at_end_mm``
    (:meth:`EpisodeTrace.places`) and ``on_grid`` (fraction of steps ending over the grid).
    Over all records: the rates, ``home_spread_mm`` of the hand at attachment
    (:func:`home_spread_mm`) and ``unreached_rest_groups``, the groups in which the episodes that
    never reached end (:func:`rest_groups`).
    :mod:`selfprior_mj.evaluation.protocol` runs the full protocol of the paper's Fig. 8.
    """
    records = []
    for k in seeds:
        env = evaluation_env(task, k, attach_step, episode_length)
        trace = run_episode(env, make_policy(env, k), seed=k)
        records.append(
            {
                "seed": k,
                **trace.outcome(reach_window),
                **trace.contact(reach_window),
                **trace.places(reach_window),
                "on_grid": float(trace.on_grid[1:].sum() / episode_length),
            }
        )
    n = len(records)
    unreached = [r for r in records if r["reached_at"] is None and r["hand_at_end_mm"]]
    return {
        "episodes": records,
        "reach_rate": sum(r["reached_at"] is not None for r in records) / n,
        "removal_rate": sum(r["removed_at"] is not None for r in records) / n,
        "on_grid": float(np.mean([r["on_grid"] for r in records])),
        "reversals": _mean_of([r["reversals"] for r in records]),
        "home_spread_mm": home_spread_mm(
            [r["hand_at_attach_mm"] for r in records if r["hand_at_attach_mm"]]
        ),
        "unreached_rest_groups": rest_groups([r["hand_at_end_mm"] for r in unreached]),
    }


def _mean_of(values: list[float | None]) -> float:
    kept = [v for v in values if v is not None]
    return float(np.mean(kept)) if kept else math.nan


def agent_policy(model: SelfPriorAgent, deterministic: bool = True, track_efe: bool = False):
    """``make_policy`` for :func:`evaluate_policy` from a trained model (``track_efe``: record
    the agent's EFE at every step, at about four times the cost of acting). Sampled actions
    (``deterministic=False``) are seeded by the evaluation seed: a rerun gives the same episode."""

    def make(env: dm_env.Environment, k: int) -> Callable[[dm_env.TimeStep], np.ndarray]:
        return Agent(model, deterministic, track_efe=track_efe, seed=EVAL_SEED_BASE + k).act

    return make


def random_policy(env: dm_env.Environment, k: int) -> Callable[[dm_env.TimeStep], np.ndarray]:
    """``make_policy`` for the random baseline: unbiased uniform babbling."""
    return UniformBabbling(env.action_spec(), seed=EVAL_SEED_BASE + k)


def babbler_policy(training: TrainingConfig):
    """``make_policy`` for the training babbler baseline: the babbling of a run's ``training``
    config (:func:`~selfprior_mj.babbling.training_babbler`), seeded by the evaluation seed.
    The ``cpu`` preset's babbler rests the hand on the skin, so it touches a sticker far more
    often than unbiased random actions: the fair control for an agent trained beside it."""

    def make(env: dm_env.Environment, k: int) -> Callable[[dm_env.TimeStep], np.ndarray]:
        return training_babbler(training, env.action_spec(), EVAL_SEED_BASE + k)

    return make


_LATTICE = (-1.0, -0.5, 0.0, 0.5, 1.0)


def lattice_step_towards(
    env: dm_env.Environment, target: tuple[float, float, float]
) -> np.ndarray:
    """The action of a lattice (-1, -0.5, 0, 0.5, 1 per joint) whose valid pose brings the hand
    centre closest to ``target = (u, v, w)`` in grid coordinates (m); zeros if none is valid.
    Reads the true state: for scripted, evaluation-only policies."""
    task, physics = env.task, env.physics
    joints = physics.controlled_joints
    lattice = np.array(list(itertools.product(_LATTICE, repeat=len(joints))))
    start = physics.joint_positions()
    best, best_distance = np.zeros(len(joints)), math.inf
    for action in lattice:
        physics.set_joint_positions(
            np.clip(start + joints.step_sizes * action, joints.low, joints.high)
        )
        if task.pose_is_valid(physics):
            u, v, w = physics.hand_position()
            # a hair of effort cost: among equally close poses, the smallest move
            distance = math.dist((u, v, w), target) + 1e-4 * float(np.abs(action).sum())
            if distance < best_distance:
                best, best_distance = action, distance
    physics.set_joint_positions(start)
    return best


def scripted_reach(
    env: dm_env.Environment, k: int, travel: str = "lifted"
) -> Callable[[dm_env.TimeStep], np.ndarray]:
    """``make_policy`` for a scripted reacher that reads the task's evaluation-only state: still
    while there is no sticker; with one, each step the action of a lattice (-1, -0.5, 0, 0.5, 1
    per joint) that brings the hand centre closest to a target over the sticker. ``travel``:
    ``lifted``, the target is just above the touch range while the hand is more than a hand
    radius away in the skin's plane (it travels without touching) and on the skin once over
    the sticker; ``skin``, the target is the sticker centre on the skin throughout (it slides
    there, touching the skin on the way wherever it is over the grid).

    Evaluation only: an upper bound for the protocol, and the reach that
    :func:`~selfprior_mj.evaluation.diagnostics.efe_of_scripted_reach` asks a model about.
    """
    if travel not in ("lifted", "skin"):
        raise ValueError(f"travel must be lifted or skin, got {travel!r}")
    task, physics = env.task, env.physics
    joints = physics.controlled_joints

    def act(time_step: dm_env.TimeStep) -> np.ndarray:
        if not task.sticker_attached:
            return np.zeros(len(joints))
        su, sv = physics.sticker_position()
        u, v, _ = physics.hand_position()
        over = math.hypot(u - su, v - sv) <= physics.hand_radius
        lift = travel == "lifted" and not over
        target_height = 1.2 * physics.tactile_grid.touch_range if lift else 0.0
        return lattice_step_towards(env, (su, sv, target_height))

    return act
