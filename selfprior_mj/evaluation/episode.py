r"""One evaluation episode, step by step: the trace the protocol scores (§4.2, Fig. 8).

An evaluation episode has no sticker for its first ``attach_step`` steps; then the caregiver
attaches one at a random place. It *reaches* when the hand-sticker 3-D distance first drops to
the reach distance (10 mm) within ``reach_window`` steps of attachment, and *removes* it when
the task removes it (10 consecutive steps in reach) in that window. Evaluation seed ``k`` runs
the environment :func:`~selfprior_mj.seeds.evaluation_env_seed` ``(k)``, never a training one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import dm_env
import numpy as np

from selfprior_mj import tasks
from selfprior_mj.seeds import EVAL_SEED_BASE, evaluation_env_seed

__all__ = [
    "EVAL_SEED_BASE",
    "EpisodeTrace",
    "evaluation_env",
    "home_spread_mm",
    "rest_groups",
    "run_episode",
]


@dataclass
class EpisodeTrace:
    """One evaluation episode, step by step; index ``t`` is the observation after ``t`` steps.

    Everything but ``efe`` comes from the task's evaluation-only state
    (``env.task.info(env.physics)``), never from what the agent saw.

    Attributes:
        seed: Evaluation seed ``k`` (the environment's seed is ``EVAL_SEED_BASE + k``).
        attach_step: When the caregiver attaches the sticker (``None``: never).
        reach_distance: Hand and sticker touch at or below this 3-D centre distance (m).
        hand: ``(T + 1, 3)`` the centre ``(u, v, w)`` of the hand :attr:`hand_name`, in the grid
            coordinates of the sticker's patch (m).
        sticker: ``(T + 1, 2)`` sticker centre ``(u, v)`` (m), NaN while there is none.
        attached: ``(T + 1,)`` whether a sticker is on the skin.
        distance: ``(T + 1,)`` 3-D hand-sticker distance (m), NaN while there is none.
        on_grid: ``(T + 1,)`` whether that hand's centre is over the sticker's patch.
        efe: The policy's expected free energy after it acted on observation ``t``, ``total``
            and per term, each ``(T + 1,)`` (NaN at the last observation, which no action
            follows); empty for policies that do not score EFE (the random baseline).
        tactile: ``(T + 1, along, across)`` uint8 frames (``round(255 * touch)``) of the
            sticker's patch, or ``None``.
        touching: ``(T + 1,)`` whether that hand touches the sticker's patch (any taxel it
            presses), or ``None`` for traces saved before it was recorded.
        patch: The skin patch the sticker is put on (and ``tactile`` is of), by its
            observation name; ``None`` for traces saved before it was recorded.
        hand_name: The hand the trace follows: on a body with several, the one nearest the
            sticker where it came closest (the hand that reached, when one did), else the
            body's first; ``None`` for traces saved before it was recorded.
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
    patch: str | None = None
    hand_name: str | None = None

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
        - ``near_reversals``: the same share over the steps taken from within twice the reach
          distance of the sticker (``None``: the hand never came that near): the dither that
          keeps a touch from becoming a removal, apart from how the hand moves elsewhere;
        - ``exits_from_reach``: how often the hand left reach with the sticker still on (and
          the window two steps longer), and ``returns_next_step``: how many of those exits
          were back in reach one step later. A hand that hops across the edge of reach returns
          after nearly every exit; one that touches and moves on, after few.
        """
        if self.attach_step is None:
            return {
                "closest_mm": None,
                "longest_in_reach": 0,
                "reversals": None,
                "near_reversals": None,
                "exits_from_reach": 0,
                "returns_next_step": 0,
            }
        _, window, touch, _ = self._touches(reach_window)
        distance = np.where(window, self.distance, np.nan)
        closest = float(np.nanmin(distance)) if np.isfinite(distance).any() else None
        inside = window & touch
        longest = run = 0
        for flag in inside:
            run = run + 1 if flag else 0
            longest = max(longest, run)
        step = np.diff(self.hand[:, :2], axis=0)  # step[t - 1]: the move into observation t
        length = np.linalg.norm(step, axis=1)
        moved = (length[1:] > 5e-4) & (length[:-1] > 5e-4)
        with np.errstate(invalid="ignore", divide="ignore"):
            cosine = (step[1:] * step[:-1]).sum(1) / (length[1:] * length[:-1])
        turned = moved & (cosine < -0.5)  # turned[t - 1]: the move out of observation t
        counted = window[2:]
        with np.errstate(invalid="ignore"):
            near = counted & (self.distance[1:-1] <= 2 * self.reach_distance)
        # an exit: in reach at t, out at t + 1 with the sticker still on, t + 2 in the window
        exit_ = inside[:-2] & ~touch[1:-1] & self.attached[1:-1] & window[2:]
        return {
            "closest_mm": None if closest is None else 1000 * closest,
            "longest_in_reach": int(longest),
            "reversals": float(turned[counted].mean()) if counted.any() else None,
            "near_reversals": float(turned[near].mean()) if near.any() else None,
            "exits_from_reach": int(exit_.sum()),
            "returns_next_step": int((exit_ & touch[2:]).sum()),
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
    hand comes back to one place (a trained actor that brings it home scores far below uniform
    babbling)."""
    points = np.asarray(points_mm, dtype=float).reshape(-1, 2)
    if not len(points):
        return math.nan
    return float(np.median(np.linalg.norm(points - np.median(points, axis=0), axis=1)))


def _first(since: np.ndarray, mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(since[hits[0]]) if len(hits) else None


def _efe_source(policy: Callable) -> Callable[[], dict[str, float]] | None:
    """Where a policy keeps its EFE after acting: an :class:`~selfprior_mj.policy.Agent` or its
    bound ``act``."""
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

    A policy that keeps ``expected_free_energy`` (an :class:`~selfprior_mj.policy.Agent`, or its ``act``) has it read
    after every action; which terms appear is whatever it reports.
    """
    task = env.task
    efe_of = _efe_source(policy)
    time_step = env.reset()
    physics = env.physics
    pairs = [(hand, patch.name) for hand in physics.hands for patch in physics.patches]
    sticker, attached, distance, nearest, tactile = [], [], [], [], []
    hands: list[dict[tuple[str, str], np.ndarray]] = []  # every hand on every patch
    scores: list[dict[str, float]] = []
    while True:
        info = task.info(physics)
        hands.append({pair: physics.hand_position(*pair) for pair in pairs})
        sticker.append(info["sticker_position"] or (math.nan, math.nan))
        attached.append(info["sticker_attached"])
        distance.append(info["hand_to_sticker_distance"])
        nearest.append(info["hand_nearest_sticker"])
        if record_tactile:  # every patch, until the sticker's patch is known
            tactile.append(
                {
                    name: np.rint(255 * frame).astype(np.uint8)
                    for name, frame in time_step.observation.items()
                    if name != "proprioception"
                }
            )
        if time_step.last():
            break
        action = policy(time_step)
        if efe_of is not None:
            scores.append(dict(efe_of()))
        time_step = env.step(action)
    patch = physics.sticker_patch  # where the caregiver put it (the first patch if nowhere)
    distance = np.asarray(distance, dtype=float)
    on = np.isfinite(distance)  # the steps with a sticker on
    hand_name = nearest[int(np.nanargmin(distance))] if on.any() else physics.hands[0]
    hand = np.asarray([step[hand_name, patch] for step in hands], dtype=float)
    grid = physics.patch(patch).grid
    names = dict.fromkeys(name for score in scores for name in score)
    efe = {
        name: np.asarray([*(score.get(name, math.nan) for score in scores), math.nan])
        for name in names
    }
    return EpisodeTrace(
        seed=seed,
        attach_step=task.attach_step,
        reach_distance=task.reach_distance(physics),
        hand=hand,
        sticker=np.asarray(sticker, dtype=float),
        attached=np.asarray(attached, dtype=bool),
        distance=distance,
        on_grid=np.asarray([grid.contains(u, v) for u, v, _ in hand.tolist()], dtype=bool),
        efe=efe,
        tactile=np.stack([skin[patch] for skin in tactile]) if record_tactile else None,
        touching=np.asarray([grid.touches(p, physics.hand_radius) for p in hand], dtype=bool),
        patch=patch,
        hand_name=hand_name,
    )


def evaluation_env(
    task: str = "sticker_reach",
    k: int = 0,
    attach_step: int = 100,
    episode_length: int = 500,
    phantom: bool = False,
    sticker_position: tuple[float, float] | None = None,
) -> dm_env.Environment:
    """The environment of evaluation seed ``k`` (:func:`~selfprior_mj.seeds.evaluation_env_seed`); with
    ``phantom`` the caregiver attaches an unfelt, invisible sticker at the same time and place
    (:class:`~selfprior_mj.tasks.StickerReach`); ``sticker_position`` (``(along, across)`` in
    metres in grid coordinates) fixes the place, which is otherwise random."""
    return tasks.load(
        task,
        seed=evaluation_env_seed(k),
        attach_step=attach_step,
        episode_length=episode_length,
        phantom=phantom,
        sticker_position=sticker_position,
    )
