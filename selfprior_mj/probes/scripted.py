"""Scripted reachers that read the task's true state: evaluation-only upper bounds, and the
reaches the diagnostics ask a model about."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import dm_env
import numpy as np

__all__ = ["lattice_step_towards", "scripted_reach"]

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
        physics.set_joint_positions(joints.clip(start + joints.step_sizes * action))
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
    :func:`~selfprior_mj.probes.diagnostics.efe_of_scripted_reach` asks a model about.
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
