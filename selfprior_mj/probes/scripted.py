"""Scripted reachers that read the task's true state: evaluation-only upper bounds, and the
reaches the diagnostics ask a model about."""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable

import dm_env
import numpy as np

__all__ = ["lattice_step_towards", "on_the_skin", "reaching_hand", "scripted_reach"]

_LATTICE = (-1.0, -0.5, 0.0, 0.5, 1.0)
_BELOW = -1e-9  # m: a hand centre lower than this under a patch's plane is below that skin


@functools.cache
def _lattice(joints: int) -> np.ndarray:
    """Every action of the lattice on ``joints`` joints, ``(5**joints, joints)``."""
    return np.array(list(itertools.product(_LATTICE, repeat=joints)))


def reaching_hand(env: dm_env.Environment) -> str:
    """The hand a scripted reach moves: the one nearest the attached sticker among the hands that
    can press its patch (:meth:`~tasks.sticker_reach.StickerReach.hand_nearest_sticker`), or the
    body's only hand with no sticker on."""
    hand = env.task.hand_nearest_sticker(env.physics)
    return hand if hand is not None else env.physics.hands[0]


def _lifted(physics, patch: str) -> float:
    """A height just above ``patch``'s touch range (m): a hand there travels without touching."""
    return 1.2 * physics.patch(patch).grid.touch_range


def on_the_skin(
    env: dm_env.Environment, hand: str, point: tuple[float, float]
) -> tuple[float, float, float]:
    """The target ``(u, v, w)`` for ``hand`` at ``point`` on the sticker's patch: on the skin
    (``w = 0``), or just above its touch range while the hand is below that skin (on the whole
    infant, on other skin under that limb), where sliding there is blocked and it must rise over
    it first."""
    physics = env.physics
    patch = physics.sticker_patch
    below = physics.hand_position(hand, patch)[2] < _BELOW
    return (point[0], point[1], _lifted(physics, patch) if below else 0.0)


def _candidates(physics, hand: str, patch: str):
    """The lattice's actions, as ``(joints moved, their step)``: the moves of ``hand``'s arm, then,
    where ``patch`` rides on another arm (the whole infant's other arm), the moves of that arm
    alone, which bring the sticker to the hand when the hand's arm is at its limits. One lattice
    per arm, never their product: ``5**10`` poses a step would be too many."""
    moving = physics.joints_moving(hand)
    for step in _lattice(len(moving)):
        yield moving, step
    carrying = np.setdiff1d(physics.joints_moving(patch), moving)
    if len(carrying):
        for step in _lattice(len(carrying)):
            if step.any():  # (keeping still was the first arm's lattice's to try)
                yield carrying, step


def lattice_step_towards(
    env: dm_env.Environment, target: tuple[float, float, float], hand: str | None = None
) -> np.ndarray:
    """The action of a lattice (-1, -0.5, 0, 0.5, 1 per joint of ``hand``'s arm, the other
    joints still; and the same for the arm that carries the sticker's patch, if another) whose
    valid pose brings ``hand``'s centre closest to ``target = (u, v, w)`` in the sticker's patch
    grid coordinates (m); zeros if none is valid. ``hand`` defaults to :func:`reaching_hand`.
    Reads the true state: for scripted, evaluation-only policies."""
    task, physics = env.task, env.physics
    joints = physics.controlled_joints
    hand = hand or reaching_hand(env)
    patch = physics.sticker_patch
    start = physics.joint_positions()
    best, best_distance = np.zeros(len(joints)), math.inf
    for moved, step in _candidates(physics, hand, patch):
        action = np.zeros(len(joints))
        action[moved] = step
        physics.set_joint_positions(joints.clip(start + joints.step_sizes * action))
        if task.pose_is_valid(physics):
            u, v, w = physics.hand_position(hand, patch)
            # a hair of effort cost: among equally close poses, the smallest move
            distance = math.dist((u, v, w), target) + 1e-4 * float(np.abs(step).sum())
            if distance < best_distance:
                best, best_distance = action, distance
    physics.set_joint_positions(start)
    return best


def scripted_reach(
    env: dm_env.Environment, k: int, travel: str = "lifted"
) -> Callable[[dm_env.TimeStep], np.ndarray]:
    """``make_policy`` for a scripted reacher that reads the task's evaluation-only state: still
    while there is no sticker; with one, each step the action of a lattice (-1, -0.5, 0, 0.5, 1
    per joint of the reaching arm) that brings the hand centre closest to a target over the
    sticker (and, on the whole infant, of the arm that carries the sticker's patch: see
    :func:`lattice_step_towards`). The hand is :func:`reaching_hand` when the sticker goes on,
    kept while it stays on.
    ``travel``: ``lifted``, the target is just above the touch range while the hand is more
    than a hand radius away in the skin's plane (it travels without touching) and on the skin
    once over the sticker; ``skin``, the target is the sticker centre on the skin throughout (it
    slides there, touching the skin on the way wherever it is over the grid); a hand below the
    sticker's skin (under that limb, on the whole infant) travels lifted until it is above it.

    Evaluation only: an upper bound for the protocol, and the reach that
    :func:`~selfprior_mj.probes.diagnostics.efe_of_scripted_reach` asks a model about.
    """
    if travel not in ("lifted", "skin"):
        raise ValueError(f"travel must be lifted or skin, got {travel!r}")
    task, physics = env.task, env.physics
    joints = physics.controlled_joints
    hand: str | None = None

    def act(time_step: dm_env.TimeStep) -> np.ndarray:
        nonlocal hand
        if not task.sticker_attached:
            hand = None
            return np.zeros(len(joints))
        hand = hand or reaching_hand(env)
        patch = physics.sticker_patch
        su, sv = physics.sticker_position()
        u, v, _ = physics.hand_position(hand, patch)
        over = math.hypot(u - su, v - sv) <= physics.hand_radius
        if travel == "lifted" and not over:
            return lattice_step_towards(env, (su, sv, _lifted(physics, patch)), hand)
        return lattice_step_towards(env, on_the_skin(env, hand, (su, sv)), hand)

    return act
