"""The sticker_reach task: the paper's action, workspace and removal rules (§4.2), the
caregiver, episode timing, determinism and dm_env conformance, for every registered task."""

from __future__ import annotations

import itertools
import math
import unittest

import numpy as np
import pytest
from conftest import place_hand
from dm_env import test_utils

from selfprior_mj import tasks
from selfprior_mj.babbling import UniformBabbling

TASKS = sorted(tasks.SUITE)


def _surface_distance(env) -> float:
    """The largest in-plane distance of a hand from the skin under it (m)."""
    return max(
        patch.grid.distance_to_surface(u, v) for patch, (u, v, _) in env.physics.hands_on_skin()
    )


def _lowest_height(env) -> float:
    """The lowest hand's height above the skin under it (m)."""
    return min(float(position[2]) for _, position in env.physics.hands_on_skin())


# -- conformance -------------------------------------------------------------------------------


def _conformance_case(name: str) -> type:
    class Conformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
        def make_object_under_test(self):
            return tasks.load(name, seed=0, attach_step=3, episode_length=40)

    Conformance.__name__ = Conformance.__qualname__ = f"TestDmEnvConformance_{name}"
    return Conformance


for _name in TASKS:
    globals()[f"TestDmEnvConformance_{_name}"] = _conformance_case(_name)


@pytest.mark.parametrize("name", TASKS)
def test_observations_are_proprioception_and_touch_only(name: str) -> None:
    env = tasks.load(name, seed=1, attach_step=0)
    time_step = env.reset()
    n_joints = len(env.physics.controlled_joints)
    patches = env.physics.patches
    assert list(time_step.observation) == ["proprioception"] + [patch.name for patch in patches]
    assert time_step.observation["proprioception"].shape == (n_joints,)
    for patch in patches:
        assert time_step.observation[patch.name].shape == patch.grid.shape
    if name != "sticker_reach_infant":  # the paper's forearm, alone
        assert [patch.grid.shape for patch in patches] == [(80, 30)]
    assert env.action_spec().shape == (n_joints,)
    np.testing.assert_array_equal(env.action_spec().minimum, -1.0)
    np.testing.assert_array_equal(env.action_spec().maximum, 1.0)
    np.testing.assert_array_equal(
        time_step.observation["proprioception"],
        env.physics.joint_positions().astype(np.float32),
    )


@pytest.mark.parametrize("name", TASKS)
def test_same_seed_gives_identical_episodes_and_other_seeds_differ(name: str) -> None:
    def episode(seed: int) -> list[np.ndarray]:
        env = tasks.load(name, seed=seed, attach_step=20, episode_length=120)
        policy = UniformBabbling(env.action_spec(), seed=7)
        time_step, frames = env.reset(), []
        while True:
            frames.append(np.concatenate([x.ravel() for x in time_step.observation.values()]))
            if time_step.last():
                return frames
            time_step = env.step(policy(time_step))

    first, again, other = episode(3), episode(3), episode(4)
    assert len(first) == 121
    np.testing.assert_array_equal(np.stack(first), np.stack(again))
    assert not np.array_equal(first[0], other[0])


# -- episode timing, reward ----------------------------------------------------------------------


def test_episode_ends_after_exactly_episode_length_steps_as_a_time_limit() -> None:
    env = tasks.load("sticker_reach", seed=0, episode_length=25)
    time_step, steps = env.reset(), 0
    while not time_step.last():
        time_step = env.step(np.zeros(3))
        steps += 1
        assert time_step.reward == 0.0
    assert steps == 25 and time_step.discount == 1.0
    assert env.reset().first() and env.task.time == 0


def test_the_default_episode_is_the_papers_1000_steps() -> None:
    assert tasks.load("sticker_reach").task.episode_length == 1000


@pytest.mark.parametrize("attach_step", [0, 1, 7])
def test_the_sticker_appears_in_the_observation_of_time_attach_step(attach_step: int) -> None:
    env = tasks.load("sticker_reach", seed=2, attach_step=attach_step)
    env.reset()
    for t in range(10):
        assert env.task.sticker_attached == (t >= attach_step), t
        assert math.isnan(env.task.hand_to_sticker_distance(env.physics)) == (t < attach_step)
        env.step(np.array([0.0, 0.0, 1.0]))  # raise the hand: no removal


def test_no_sticker_without_attach_step() -> None:
    env = tasks.load("sticker_reach", seed=0, episode_length=50)
    env.reset()
    for _ in range(50):
        env.step(np.zeros(3))
        assert not env.task.sticker_attached


def test_random_stickers_lie_fully_on_the_grid() -> None:
    env = tasks.load("sticker_reach", seed=5, attach_step=0)
    grid, radius = env.physics.tactile_grid, env.physics.sticker_radius
    positions = []
    for _ in range(300):
        env.reset()
        u, v = env.physics.sticker_position()
        assert grid.contains(u, v, margin=radius)
        positions.append((u, v))
    positions = np.array(positions)
    # ... and cover it: both ends and both edges are used.
    assert positions[:, 0].min() < 0.01 and positions[:, 0].max() > 0.07
    assert positions[:, 1].min() < 0.007 and positions[:, 1].max() > 0.023


def test_attach_sticker_at_a_position_shows_a_sticker_disk(physics=None) -> None:
    env = tasks.load("sticker_reach", seed=0)
    env.reset()
    place_hand(env.physics, 0.070, 0.025, 0.015)  # hand raised, out of touch range
    env.task.attach_sticker(env.physics, position=(0.020, 0.012))
    assert env.task.sticker_attached
    np.testing.assert_allclose(env.physics.sticker_position(), [0.020, 0.012])
    tactile = env.task.get_observation(env.physics)["tactile"]
    assert (tactile == 1.0).sum() == pytest.approx(math.pi * 16, rel=0.1)
    assert tactile[20, 12] == 1.0 and tactile[26, 12] == 0.0
    world = env.physics.data.ptr.site("sticker").xpos
    np.testing.assert_allclose(env.physics.to_grid(world)[:2], [0.020, 0.012], atol=1e-12)
    env.task.detach_sticker(env.physics)
    assert not env.task.get_observation(env.physics)["tactile"].any()


@pytest.mark.parametrize("position", [(0.002, 0.015), (0.040, 0.0275), (0.079, 0.01), (-1, 0)])
def test_a_sticker_not_fully_on_the_grid_is_refused(position: tuple) -> None:
    env = tasks.load("sticker_reach", seed=0)
    env.reset()
    with pytest.raises(ValueError, match="not fully on the grid"):
        env.task.attach_sticker(env.physics, position=position)
    assert not env.task.sticker_attached


# -- removal ----------------------------------------------------------------------------------------


def _hand_on_sticker(height: float = 0.0):
    env = tasks.load("sticker_reach", seed=0)
    env.reset()
    place_hand(env.physics, 0.030, 0.015, height)
    env.task.attach_sticker(env.physics, position=(0.030, 0.015))
    return env


def test_sticker_is_removed_after_exactly_10_consecutive_steps_in_reach() -> None:
    env = _hand_on_sticker()
    for step in range(1, 10):
        time_step = env.step(np.zeros(3))
        assert env.task.sticker_attached, f"removed after only {step} steps"
        assert env.task.steps_in_contact == step
        assert (time_step.observation["tactile"] == 1.0).sum() > 100  # hand + sticker
    time_step = env.step(np.zeros(3))
    assert not env.task.sticker_attached
    # The 10th observation already shows the arm without the sticker: only the hand's disk.
    assert (time_step.observation["tactile"] > 0).sum() == pytest.approx(113, abs=6)


def test_reach_is_the_3d_distance_up_to_the_sum_of_radii() -> None:
    """10 mm = 6 mm hand + 4 mm sticker, measured in 3-D: a hand 9 mm above the sticker centre
    is in reach, one 10.5 mm above is not."""
    env = _hand_on_sticker(height=0.009)
    assert env.task.reach_distance(env.physics) == pytest.approx(0.010)
    assert env.task.hand_to_sticker_distance(env.physics) == pytest.approx(0.009)
    for _ in range(10):
        env.step(np.zeros(3))
    assert not env.task.sticker_attached
    env = _hand_on_sticker(height=0.0105)
    for _ in range(30):
        env.step(np.zeros(3))
    assert env.task.sticker_attached and env.task.steps_in_contact == 0


def test_leaving_the_sticker_restarts_the_count() -> None:
    env = _hand_on_sticker()
    for _ in range(9):
        env.step(np.zeros(3))
    for _ in range(2):  # 2 steps up: 1 mm above is still in reach, so raise it by hand
        place_hand(env.physics, 0.030, 0.015, 0.020)
        env.step(np.zeros(3))
    assert env.task.steps_in_contact == 0 and env.task.sticker_attached
    place_hand(env.physics, 0.030, 0.015, 0.0)
    for _ in range(9):
        env.step(np.zeros(3))
    assert env.task.sticker_attached
    env.step(np.zeros(3))
    assert not env.task.sticker_attached


def test_the_caregiver_attaches_at_the_chosen_place_every_episode() -> None:
    env = tasks.load("sticker_reach", seed=3, attach_step=5, sticker_position=(0.050, 0.020))
    for _ in range(2):
        env.reset()
        for _ in range(5):
            env.step(np.zeros(3))
        assert env.task.sticker_attached
        np.testing.assert_allclose(env.physics.sticker_position(), (0.050, 0.020))


def test_a_chosen_place_off_the_grid_is_refused_at_reset() -> None:
    env = tasks.load("sticker_reach", seed=0, attach_step=50, sticker_position=(0.001, 0.015))
    with pytest.raises(ValueError, match="not fully on the grid"):
        env.reset()
    with pytest.raises(ValueError, match="along, across"):
        tasks.load("sticker_reach", sticker_position=(0.05,))


def test_the_caregiver_reattaches_at_the_same_place_after_removal() -> None:
    """With ``reattach_after = 7`` the sticker is back, where it came off, 7 steps after the
    removal, and comes off again after 10 more steps in reach."""
    env = tasks.load("sticker_reach", seed=0, reattach_after=7)
    env.reset()
    place_hand(env.physics, 0.030, 0.015, 0.0)
    env.task.attach_sticker(env.physics, position=(0.030, 0.015))
    for _ in range(10):
        env.step(np.zeros(3))
    assert not env.task.sticker_attached
    place_hand(env.physics, 0.060, 0.015, 0.020)  # away, so the count does not restart at once
    for step in range(1, 8):
        env.step(np.zeros(3))
        assert env.task.sticker_attached == (step == 7), step
    np.testing.assert_allclose(env.physics.sticker_position(), (0.030, 0.015))
    place_hand(env.physics, 0.030, 0.015, 0.0)
    for _ in range(10):
        env.step(np.zeros(3))
    assert not env.task.sticker_attached


@pytest.mark.parametrize("value", [0, -3, 2.5])
def test_a_bad_reattach_delay_is_refused(value) -> None:
    with pytest.raises(ValueError, match="reattach_after"):
        tasks.load("sticker_reach", reattach_after=value)


# -- actions and the workspace -------------------------------------------------------------------


def test_an_action_moves_each_joint_by_its_step_size() -> None:
    env = tasks.load("sticker_reach", seed=0)
    env.reset()
    place_hand(env.physics, 0.040, 0.015, 0.010)
    before = env.physics.joint_positions()
    env.step(np.array([0.5, -1.0, 0.2]))
    np.testing.assert_allclose(
        env.physics.joint_positions() - before, [0.025, -0.05, 0.0001], atol=1e-12
    )
    env.step(np.array([-3.0, 2.0, -5.0]))  # out-of-range actions are clipped to [-1, 1]
    np.testing.assert_allclose(
        env.physics.joint_positions() - before, [-0.025, 0.0, -0.0004], atol=1e-12
    )


def test_joint_limits_clip() -> None:
    env = tasks.load("sticker_reach", seed=0)
    env.reset()
    place_hand(env.physics, 0.040, 0.015, 0.0197)
    for _ in range(5):
        env.step(np.array([0.0, 0.0, 1.0]))
    assert env.physics.joint_positions()[2] == pytest.approx(0.020)
    place_hand(env.physics, 0.040, 0.015, 0.0003)
    env.step(np.array([0.0, 0.0, -1.0]))
    assert env.physics.joint_positions()[2] == 0.0


def test_actions_crossing_the_15mm_boundary_are_discarded_and_others_applied() -> None:
    """From a pose 14.9 mm from the sensor surface, try every corner action: those whose new
    hand centre would lie more than 15 mm away keep the previous pose, the rest move."""
    env = tasks.load("sticker_reach", seed=0)
    env.reset()
    physics, joints = env.physics, env.physics.controlled_joints
    discarded = applied = 0
    for action in itertools.product((-1.0, 0.0, 1.0), repeat=3):
        place_hand(physics, 0.040, -0.0149, 0.005)
        start = physics.joint_positions()
        assert _surface_distance(env) == pytest.approx(0.0149)
        proposed = np.clip(start + joints.step_sizes * action, joints.low, joints.high)
        physics.set_joint_positions(proposed)
        outside = _surface_distance(env) > 0.015
        physics.set_joint_positions(start)
        env.step(np.array(action))
        if outside:
            np.testing.assert_array_equal(physics.joint_positions(), start)
            assert env.task.action_discarded
            discarded += 1
        else:
            np.testing.assert_allclose(physics.joint_positions(), proposed, atol=1e-15)
            assert not env.task.action_discarded
            applied += 1
    assert discarded >= 3 and applied >= 3


@pytest.mark.parametrize("name", TASKS)
def test_babbling_never_leaves_the_workspace(name: str) -> None:
    env = tasks.load(name, seed=0, episode_length=500)
    policy = UniformBabbling(env.action_spec(), seed=0)
    time_step, distances, discarded = env.reset(), [], 0
    for _ in range(2000):
        time_step = env.step(policy(time_step))
        distances.append(_surface_distance(env))
        discarded += env.task.action_discarded
        assert _lowest_height(env) >= -1e-12
    assert max(distances) <= 0.015 + 1e-12
    assert discarded > 0  # the boundary is reached and enforced


@pytest.mark.parametrize("name", TASKS)
def test_reset_draws_random_valid_poses(name: str) -> None:
    env = tasks.load(name, seed=0)
    poses = []
    for _ in range(50):
        env.reset()
        assert _surface_distance(env) <= 0.015
        poses.append(env.physics.joint_positions())
    assert np.std(np.array(poses), axis=0).min() > 0


@pytest.mark.parametrize("name", TASKS)
def test_babbling_touches_the_skin(name: str) -> None:
    """Every body's hand can press the skin (the higher-DoF arms through their shoulder
    elevation)."""
    env = tasks.load(name, seed=0, episode_length=3000)
    patches = [patch.name for patch in env.physics.patches]
    policy = UniformBabbling(env.action_spec(), seed=0)
    time_step, touched = env.reset(), 0
    for _ in range(3000):
        time_step = env.step(policy(time_step))
        touched += any(time_step.observation[name].max() > 0 for name in patches)
    assert touched > 100


# -- bad input -----------------------------------------------------------------------------------


def test_bad_actions_raise_and_leave_the_state_alone() -> None:
    env = tasks.load("sticker_reach", seed=0)
    env.reset()
    before = env.physics.joint_positions()
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, np.nan, 0.0]))
    np.testing.assert_array_equal(env.physics.joint_positions(), before)
    assert env.task.time == 0


def test_bad_names_and_options_say_what_is_valid() -> None:
    with pytest.raises(KeyError, match="sticker_reach"):
        tasks.load("sticker_grab")
    with pytest.raises(TypeError, match="attach_step"):
        tasks.load("sticker_reach", attach_stp=3)
    for bad in (
        {"attach_step": -1},
        {"attach_step": 2.5},
        {"episode_length": 0},
        {"removal_steps": 0},
        {"workspace_margin": -0.01},
    ):
        with pytest.raises(ValueError):
            tasks.load("sticker_reach", **bad)


def test_evaluation_quantities_come_from_the_task_not_the_observation() -> None:
    env = tasks.load("sticker_reach", seed=0, attach_step=0)
    time_step = env.reset()
    info = env.task.info(env.physics)
    assert set(info) == {
        "time",
        "sticker_attached",
        "sticker_patch",
        "sticker_position",
        "hand_position",
        "hand_on_grid",
        "hand_touching",
        "hands",
        "hand_nearest_sticker",
        "hand_to_sticker_distance",
        "steps_in_contact",
        "action_discarded",
    }
    assert info["sticker_attached"] and info["hand_to_sticker_distance"] > 0
    assert info["sticker_patch"] == "tactile" and info["hand_nearest_sticker"] == "right_hand"
    assert info["hands"]["right_hand"]["position"] == info["hand_position"]
    assert set(time_step.observation) == {"proprioception", "tactile"}
