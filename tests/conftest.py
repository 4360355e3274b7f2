"""Shared fixtures and helpers: the paper's body, inverse kinematics to place its hand, and a
fresh debug-preset agent with a tiny batch to update it on."""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
import pytest
import torch

import selfprior_mj  # noqa: F401  (chooses the GL backend before mujoco is imported)
from selfprior_mj import tasks
from selfprior_mj.body import InfantPhysics
from selfprior_mj.config import Config, debug
from selfprior_mj.training import SelfPriorAgent


@pytest.fixture
def physics() -> InfantPhysics:
    """The paper's body (infant.xml), freshly loaded."""
    return tasks.make_physics("infant.xml")


def arm_lengths(physics: InfantPhysics) -> tuple[float, float]:
    """Right upper arm and forearm lengths (m), read from the model's body offsets."""
    model = physics.model.ptr
    return (
        float(np.linalg.norm(model.body("right_forearm").pos)),
        float(np.linalg.norm(model.body("right_hand").pos)),
    )


def inverse_kinematics(physics: InfantPhysics, u: float, v: float) -> tuple[float, float]:
    """Shoulder and elbow angles (rad) that put the hand centre over grid point ``(u, v)``.

    Two-link planar IK in the paper's convention (angles from the shoulder line, elbow relative
    to the upper arm, both counter-clockwise on the right arm), elbow-positive branch.
    """
    upper, fore = arm_lengths(physics)
    shoulder = physics.model.ptr.body("right_upper_arm").pos[:2]
    target = physics.from_grid(np.array([u, v, 0.0]))[:2] - shoulder
    r2 = float(target @ target)
    cos_elbow = (r2 - upper**2 - fore**2) / (2 * upper * fore)
    elbow = math.acos(max(-1.0, min(1.0, cos_elbow)))
    shoulder_angle = math.atan2(target[1], target[0]) - math.atan2(
        fore * math.sin(elbow), upper + fore * math.cos(elbow)
    )
    return shoulder_angle, elbow


def place_hand(physics: InfantPhysics, u: float, v: float, height: float) -> None:
    """Puts the hand over grid point ``(u, v)`` at ``height`` (m) above the skin."""
    shoulder, elbow = inverse_kinematics(physics, u, v)
    physics.set_joint_positions(np.array([shoulder, elbow, height]))


_LATTICE_3 = np.array(list(itertools.product((-1.0, 0.0, 1.0), repeat=3)))


def greedy_towards_sticker(env) -> np.ndarray:
    """A privileged scripted reacher's action on the paper's body: of the 27 actions in
    {-1, 0, 1}^3, the one whose valid pose brings the hand closest to the sticker (the first of
    equals; no move before the sticker is on). The pose is left as it was."""
    task, physics = env.task, env.physics
    if not task.sticker_attached:
        return np.zeros(3)
    joints, pose = physics.controlled_joints, physics.joint_positions()
    best, best_distance = np.zeros(3), math.inf
    for action in _LATTICE_3:
        physics.set_joint_positions(
            np.clip(pose + joints.step_sizes * action, joints.low, joints.high)
        )
        if task.pose_is_valid(physics):
            distance = task.hand_to_sticker_distance(physics)
            if distance < best_distance - 1e-12:
                best, best_distance = action, distance
    physics.set_joint_positions(pose)
    return best


@functools.cache
def _sticker_reach():
    return tasks.load("sticker_reach")


def debug_agent(config: Config | None = None, learned_cost=None) -> SelfPriorAgent:
    """A fresh agent for sticker_reach of ``config`` (the debug preset by default), its
    initial weights seeded; ``learned_cost`` plugs a :class:`~selfprior_mj.efe.LearnedCost`."""
    torch.manual_seed(0)
    env = _sticker_reach()
    return SelfPriorAgent(
        config or debug(), env.observation_spec(), env.action_spec(), learned_cost=learned_cost
    )


class ToyCost(torch.nn.Module):
    """A learned cost other than the privileged one, plugged in the same way: a linear head on
    ``h`` regressing how many steps each environment has been collected for. It records whether
    its parameters could learn each time it is asked for a cost (they must not in imagination).
    """

    name = "toy"
    module_name = "toy_head"

    def __init__(self, deterministic: int) -> None:
        super().__init__()
        self.head = torch.nn.Linear(deterministic, 1)
        self.steps: int = 0
        self.learning: list[bool] = []

    def target(self, info) -> float:
        assert "hand_to_sticker_distance" in info  # the task's info, as collection reads it
        self.steps += 1
        return float(self.steps - 1)

    def cost(self, state) -> torch.Tensor:
        self.learning.append(self.head.weight.requires_grad)
        return self.head(state.h).squeeze(-1)

    def loss(self, state, target: torch.Tensor) -> torch.Tensor:
        return (self.cost(state) - target).abs().mean()


def tiny_batch() -> dict[str, np.ndarray]:
    """Two babbling sequences of 6 steps, one with a sticker."""
    return {
        "tactile": np.zeros((2, 6, 80, 30), np.float32),
        "proprioception": np.zeros((2, 6, 3), np.float32),
        "prev_action": np.zeros((2, 6, 3), np.float32),
        "is_first": np.eye(6, dtype=bool)[[0, 0]],
        "sticker": np.array([True, False]),
        "random": np.array([True, True]),
    }
