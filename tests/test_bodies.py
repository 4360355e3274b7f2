"""The contract every body meets, checked for each registered body (docs/bodies.md).

One entry of :data:`CASES` per body: its task, its MJCF file, the controlled joints it declares
and, optionally, an analytic way to put its hand over a grid point. Adding a body means adding one
entry; :func:`test_every_registered_task_and_body_has_an_entry` fails until it is there. Bodies
without an analytic placement get :func:`reach`, a numerical inverse kinematics that needs nothing
but the joints the MJCF declares.

The task-level checks that already run for every registered task live in ``test_task.py`` (dm_env
conformance, determinism for a seed, babbling stays in the workspace and touches the skin, reset
draws varied valid poses); the paper's numbers for the 3-DoF body are in ``test_body.py``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from conftest import place_hand

from selfprior_mj import assets, tasks
from selfprior_mj.body import InfantPhysics


@dataclass(frozen=True)
class BodyCase:
    """A registered body.

    Arguments:
        task: Its key in ``tasks.SUITE``.
        body: Its MJCF file in ``selfprior_mj.assets`` (listed in ``assets.BODIES``).
        joints: The controlled joints it declares, in actuator order.
        place_hand: ``place_hand(physics, u, v, height)``, putting the hand centre at grid point
            ``(u, v)`` and ``height`` above the skin (metres); ``None``: :func:`reach`.
    """

    task: str
    body: str
    joints: tuple[str, ...]
    place_hand: Callable[[InfantPhysics, float, float, float], None] | None = None


CASES = [
    BodyCase(
        "sticker_reach",
        "infant.xml",
        ("right_shoulder", "right_elbow", "hand_height"),
        place_hand,
    ),
    BodyCase(
        "sticker_reach_arm5",
        "infant_arm5.xml",
        (
            "right_shoulder_yaw",
            "right_shoulder_pitch",
            "right_shoulder_roll",
            "right_elbow",
            "right_wrist",
        ),
    ),
]

bodies = pytest.mark.parametrize("case", CASES, ids=[case.task for case in CASES])


def reach(physics: InfantPhysics, u: float, v: float, height: float) -> None:
    """Puts the hand centre at grid point ``(u, v, height)`` within the joint ranges, by damped
    least squares from several starting poses; fails if no pose gets within 1e-10 m."""
    joints = physics.controlled_joints
    target = np.array([u, v, height])
    rng = np.random.default_rng(0)
    starts = [0.5 * (joints.low + joints.high)]
    starts += [rng.uniform(joints.low, joints.high) for _ in range(30)]
    for q in starts:
        for _ in range(100):
            physics.set_joint_positions(q)
            error = target - physics.hand_position()
            if np.linalg.norm(error) < 1e-10:
                return
            jacobian = np.empty((3, len(joints)))
            for i in range(len(joints)):
                dq = np.zeros(len(joints))
                dq[i] = 1e-7
                physics.set_joint_positions(q + dq)
                jacobian[:, i] = (physics.hand_position() - (target - error)) / 1e-7
            step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + 1e-8 * np.eye(3), error)
            q = np.clip(q + step, joints.low, joints.high)
    raise AssertionError(f"the hand cannot reach grid point {(u, v, height)}")


def put_hand(case: BodyCase, physics: InfantPhysics, u: float, v: float, height: float) -> None:
    """Places the hand with the body's own placement (or :func:`reach`) and checks it got there."""
    (case.place_hand or reach)(physics, u, v, height)
    np.testing.assert_allclose(physics.hand_position(), [u, v, height], atol=1e-9)


def _fingerprint(physics: InfantPhysics) -> tuple:
    model = physics.model.ptr
    arrays = (model.body_pos, model.jnt_range, model.actuator_gear, model.geom_size)
    return (model.nbody, model.njnt, model.ngeom, model.nsite) + tuple(a.tobytes() for a in arrays)


def _lit_by_disk(physics: InfantPhysics, u: float, v: float, radius: float) -> np.ndarray:
    """The taxels whose centres lie within ``radius`` of ``(u, v)``: the skin's rule."""
    centres_u, centres_v = physics.tactile_grid.taxel_centres
    return np.hypot(centres_u[:, None] - u, centres_v[None, :] - v) <= radius * (1 + 1e-9)


# -- the registry ------------------------------------------------------------------------------


def test_every_registered_task_and_body_has_an_entry() -> None:
    assert sorted(case.task for case in CASES) == sorted(tasks.SUITE)
    assert sorted(case.body for case in CASES) == sorted(assets.BODIES)


@bodies
def test_the_task_runs_the_body_file_of_its_entry(case: BodyCase) -> None:
    env = tasks.load(case.task, seed=0)
    assert _fingerprint(env.physics) == _fingerprint(tasks.make_physics(case.body))


# -- what the MJCF names -----------------------------------------------------------------------


@bodies
def test_named_accessors_resolve_to_sizes_that_make_a_task(case: BodyCase) -> None:
    physics = tasks.make_physics(case.body)
    model = physics.model.ptr
    joints = physics.controlled_joints
    assert joints.names == case.joints
    assert np.all(joints.low < joints.high)
    # A step is a move, smaller than the joint's range.
    assert np.all(joints.step_sizes > 0)
    assert np.all(joints.step_sizes < joints.high - joints.low)
    grid = physics.tactile_grid
    assert grid.shape[0] >= 1 and grid.shape[1] >= 1
    np.testing.assert_allclose(np.multiply(grid.pitch, grid.shape), grid.size)
    assert physics.hand_radius > 0 and grid.touch_range > 0
    # The sticker fits on the skin and rides on the skin's body.
    assert 0 < 2 * physics.sticker_radius <= min(grid.size)
    sticker, skin = model.site("sticker"), model.site("tactile_grid")
    assert sticker.bodyid[0] == skin.bodyid[0]
    assert model.geom("right_hand").bodyid[0] != skin.bodyid[0]  # the hand moves over the skin


@bodies
def test_the_body_includes_the_shared_scene(case: BodyCase) -> None:
    """The cameras videos use, 20 ms per step (50 fps videos), skin and sticker in a rendered
    site group (MuJoCo draws groups 0-2 by default; the scene's sites default to 3)."""
    env = tasks.load(case.task, seed=0)
    model = env.physics.model.ptr
    for camera in ("top", "oblique"):
        model.camera(camera)
    assert env.control_timestep() == pytest.approx(0.02)
    assert model.site("tactile_grid").group[0] < 3 and model.site("sticker").group[0] < 3


# -- the joints --------------------------------------------------------------------------------


@bodies
def test_reset_poses_lie_within_the_ranges_and_the_workspace(case: BodyCase) -> None:
    env = tasks.load(case.task, seed=0)
    joints = env.physics.controlled_joints
    for _ in range(30):
        time_step = env.reset()
        q = env.physics.joint_positions()
        assert np.all(joints.low <= q) and np.all(q <= joints.high)
        assert env.task.pose_is_valid(env.physics)
        np.testing.assert_array_equal(
            time_step.observation["proprioception"], q.astype(np.float32)
        )


@bodies
def test_an_action_of_one_moves_each_joint_by_its_step_size(case: BodyCase) -> None:
    """From reset poses, +-1 (and +-2.5, clipped to +-1) on one joint moves that joint by its step
    (clipped to its range) and no other, unless the workspace rule discards the action; each joint
    makes full, unclipped steps in both directions."""
    env = tasks.load(case.task, seed=0)
    physics, joints = env.physics, env.physics.controlled_joints
    full_steps = np.zeros((len(joints), 2), dtype=int)
    for _ in range(20):
        env.reset()
        for i in range(len(joints)):
            for k, sign in enumerate((1.0, -1.0)):
                for magnitude in (1.0, 2.5):
                    start = physics.joint_positions()
                    action = np.zeros(len(joints))
                    action[i] = sign * magnitude
                    env.step(action)
                    moved = physics.joint_positions()
                    if env.task.action_discarded:
                        np.testing.assert_array_equal(moved, start)
                        continue
                    expected = start.copy()
                    expected[i] = np.clip(
                        start[i] + sign * joints.step_sizes[i], *joints.ranges[i]
                    )
                    physics.set_joint_positions(expected)
                    if physics.hand_position()[2] < 0:  # the skin stops it (the next test)
                        physics.set_joint_positions(moved)
                        assert 0 <= physics.hand_position()[2] <= 1e-11
                        assert 0 <= (moved[i] - start[i]) * sign < joints.step_sizes[i]
                        physics.set_joint_positions(start)
                        continue
                    physics.set_joint_positions(moved)
                    np.testing.assert_allclose(moved, expected, rtol=0, atol=1e-12)
                    if abs(moved[i] - start[i]) == pytest.approx(joints.step_sizes[i]):
                        full_steps[i, k] += 1
                    physics.set_joint_positions(start)
    assert np.all(full_steps > 0), dict(zip(joints.names, full_steps.tolist(), strict=True))


@bodies
def test_joint_limits_clip_a_step(case: BodyCase) -> None:
    """A joint a fraction of a step from a limit stops exactly at it, from every valid pose tried;
    each joint has a limit that the workspace lets the hand come to (a range with neither limit
    in the workspace would be wider than the body can use)."""
    env = tasks.load(case.task, seed=0)
    env.reset()
    physics, joints = env.physics, env.physics.controlled_joints
    rng = np.random.default_rng(0)
    clipped = np.zeros((len(joints), 2), dtype=bool)
    for i in range(len(joints)):
        for k, sign in enumerate((1.0, -1.0)):
            limit = joints.high[i] if sign > 0 else joints.low[i]
            for _ in range(2000):
                q = rng.uniform(joints.low, joints.high)
                q[i] = limit - 0.4 * sign * joints.step_sizes[i]
                physics.set_joint_positions(q)
                if not env.task.pose_is_valid(physics):
                    continue
                action = np.zeros(len(joints))
                action[i] = sign
                env.step(action)
                if not env.task.action_discarded:
                    assert physics.joint_positions()[i] == limit
                    clipped[i, k] = True
                    break
    assert clipped.any(axis=1).all(), dict(zip(joints.names, clipped.tolist(), strict=True))


# -- the skin ----------------------------------------------------------------------------------


@bodies
def test_the_skin_stops_a_pressed_hand_and_lets_it_slide(case: BodyCase) -> None:
    """A hand pressed on the skin (well inside the workspace) that is pushed further down stops
    on the skin, as the paper's hand stops at height 0, and the rest of the move goes on: no
    action is discarded, the hand never goes below the skin, and it slides over it."""
    env = tasks.load(case.task, seed=0)
    env.reset()
    physics, grid = env.physics, env.physics.tactile_grid
    rng = np.random.default_rng(0)
    stopped, slid = 0, 0
    for _ in range(40):
        u, v = rng.uniform(0.3, 0.7) * grid.size[0], rng.uniform(0.3, 0.7) * grid.size[1]
        put_hand(case, physics, u, v, 0.0)
        for _ in range(5):
            start_q, start = physics.joint_positions(), physics.hand_position()
            action = rng.uniform(-1, 1, len(physics.controlled_joints))
            joints = physics.controlled_joints
            physics.set_joint_positions(
                np.clip(start_q + joints.step_sizes * action, joints.low, joints.high)
            )
            free_height = physics.hand_position()[2]
            physics.set_joint_positions(start_q)
            env.step(action)
            assert not env.task.action_discarded
            height = physics.hand_position()[2]
            assert height >= 0
            if free_height < 0:  # a body whose joint limits do not stop it at the skin
                assert height <= 1e-11
            stopped += height <= 1e-11
            slid += np.hypot(*(physics.hand_position() - start)[:2]) > 1e-4
    assert stopped > 20 and slid > 150, (stopped, slid)


@bodies
def test_a_pressed_hand_lights_its_disk_and_a_raised_one_nothing(case: BodyCase) -> None:
    env = tasks.load(case.task, seed=0)
    env.reset()
    physics = env.physics
    grid, radius = physics.tactile_grid, physics.hand_radius
    spec = env.observation_spec()["tactile"]
    for fu, fv in [(0.5, 0.5), (0.27, 0.71)]:
        u, v = fu * grid.size[0], fv * grid.size[1]
        disk = _lit_by_disk(physics, u, v, radius)
        assert disk.sum() == pytest.approx(math.pi * radius**2 / np.prod(grid.pitch), rel=0.1)
        for height, intensity in [(0.0, 1.0), (0.5 * grid.touch_range, 0.5)]:
            put_hand(case, physics, u, v, height)
            frame = env.task.get_observation(physics)["tactile"]
            assert frame.shape == grid.shape == spec.shape and frame.dtype == spec.dtype
            np.testing.assert_array_equal(frame > 0, disk)
            np.testing.assert_allclose(frame[disk], intensity, rtol=1e-5)
        put_hand(case, physics, u, v, 1.5 * grid.touch_range)
        assert not env.task.get_observation(physics)["tactile"].any()
    # Beside the skin's near edge, in its plane: nothing.
    put_hand(case, physics, 0.5 * grid.size[0], -radius - 0.001, 0.0)
    assert not env.task.get_observation(physics)["tactile"].any()


@bodies
def test_the_sticker_attaches_on_the_grid_and_reads_as_a_full_touch(case: BodyCase) -> None:
    env = tasks.load(case.task, seed=0)
    env.reset()
    physics, task = env.physics, env.task
    grid, radius = physics.tactile_grid, physics.sticker_radius
    model, data = physics.model.ptr, physics.data.ptr
    put_hand(case, physics, 0.5 * grid.size[0], 0.5 * grid.size[1], 1.5 * grid.touch_range)
    for _ in range(30):
        task.attach_sticker(physics)  # a random place
        u, v = physics.sticker_position()
        assert grid.contains(u, v, margin=radius)
        # The site is where the task says, just above the skin, and shown.
        su, sv, sw = physics.to_grid(data.site("sticker").xpos)
        np.testing.assert_allclose([su, sv], [u, v], atol=1e-9)
        assert 0 <= sw <= 0.001
        assert model.site("sticker").rgba[3] > 0
        frame = task.get_observation(physics)["tactile"]
        np.testing.assert_array_equal(frame == 1.0, _lit_by_disk(physics, u, v, radius))
        assert set(np.unique(frame).tolist()) == {0.0, 1.0}
        task.detach_sticker(physics)
        assert model.site("sticker").rgba[3] == 0
        assert not task.get_observation(physics)["tactile"].any()
    with pytest.raises(ValueError, match="not fully on the grid"):
        task.attach_sticker(physics, position=(0.0, 0.0))


@bodies
@pytest.mark.parametrize("removal_steps", [None, 3])
def test_removal_after_the_configured_steps_in_reach(
    case: BodyCase, removal_steps: int | None
) -> None:
    """A hand on the skin within hand + sticker radius of the sticker's centre removes it on the
    ``removal_steps``-th step; one just out of reach never does."""
    options = {} if removal_steps is None else {"removal_steps": removal_steps}
    env = tasks.load(case.task, seed=0, **options)
    env.reset()
    physics, task = env.physics, env.task
    grid, n = physics.tactile_grid, task.removal_steps
    u, v = 0.5 * grid.size[0], 0.5 * grid.size[1]
    reach_distance = physics.hand_radius + physics.sticker_radius
    assert task.reach_distance(physics) == pytest.approx(reach_distance)
    still = np.zeros(len(physics.controlled_joints))

    put_hand(case, physics, u + 1.05 * reach_distance, v, 0.0)
    task.attach_sticker(physics, position=(u, v))
    for _ in range(2 * n):
        env.step(still)
    assert task.sticker_attached and task.steps_in_contact == 0

    put_hand(case, physics, u + 0.9 * reach_distance, v, 0.0)
    for step in range(1, n):
        frame = env.step(still).observation["tactile"]
        assert task.sticker_attached and task.steps_in_contact == step
        assert np.all(frame[_lit_by_disk(physics, u, v, physics.sticker_radius)] == 1.0)
    frame = env.step(still).observation["tactile"]
    assert not task.sticker_attached
    # The n-th observation already shows the skin without the sticker: the hand's disk only.
    hand_u, hand_v, _ = physics.hand_position()
    np.testing.assert_array_equal(
        frame > 0, _lit_by_disk(physics, hand_u, hand_v, physics.hand_radius)
    )


# -- the observation ---------------------------------------------------------------------------


@bodies
def test_observations_meet_a_spec_bounded_by_the_joint_ranges(case: BodyCase) -> None:
    env = tasks.load(case.task, seed=0, attach_step=0, episode_length=200)
    spec = env.observation_spec()
    joints = env.physics.controlled_joints
    assert list(spec) == ["proprioception", "tactile"]
    proprioception = spec["proprioception"]
    assert proprioception.shape == (len(joints),) and proprioception.dtype == np.float32
    np.testing.assert_array_equal(proprioception.minimum, joints.low.astype(np.float32))
    np.testing.assert_array_equal(proprioception.maximum, joints.high.astype(np.float32))
    assert spec["tactile"].shape == env.physics.tactile_grid.shape
    rng = np.random.default_rng(0)
    time_step = env.reset()
    while True:
        for name, array in time_step.observation.items():
            assert array.dtype == spec[name].dtype
            spec[name].validate(array)
        if time_step.last():
            break
        time_step = env.step(rng.uniform(-1, 1, len(joints)))
