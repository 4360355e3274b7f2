"""The contract every body meets, checked for each registered body (docs/bodies.md).

One entry of :data:`CASES` per body: its task, its MJCF file, the controlled joints, hands and
skin patches it declares and, optionally, an analytic way to put its hand over a grid point.
Adding a body means adding one entry; :func:`test_every_registered_task_and_body_has_an_entry`
fails until it is there. Bodies without an analytic placement get :func:`reach`, a numerical
inverse kinematics that needs nothing but the joints the MJCF declares.

The skin's checks run for every patch, each pressed by a hand that can press it (:func:`pairs`);
on a body with one hand and one patch that is the one pair, as it was.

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
            ``(u, v)`` and ``height`` above the skin (metres); ``None``: :func:`reach`. Only
            for a body with one hand and one patch.
        hands: Its hands, in model order.
        patches: Its skin patches (site names, the observation's keys), in model order.
    """

    task: str
    body: str
    joints: tuple[str, ...]
    place_hand: Callable[[InfantPhysics, float, float, float], None] | None = None
    hands: tuple[str, ...] = ("right_hand",)
    patches: tuple[str, ...] = ("tactile",)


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
    BodyCase(
        "sticker_reach_infant",
        "infant_whole.xml",
        tuple(
            f"{side}_{joint}"
            for side in ("left", "right")
            for joint in ("shoulder_yaw", "shoulder_pitch", "shoulder_roll", "elbow", "wrist")
        ),
        hands=("left_hand", "right_hand"),
        patches=(
            "tactile_torso",
            "tactile_left_upper_arm",
            "tactile_left_forearm",
            "tactile_right_upper_arm",
            "tactile_right_forearm",
        ),
    ),
]

bodies = pytest.mark.parametrize("case", CASES, ids=[case.task for case in CASES])


def _hand_joints(physics: InfantPhysics, hand: str, patch: str | None = None) -> np.ndarray:
    """The controlled joints that move ``hand``, or (with ``patch``) move it over that patch
    (a mask): on a body with two arms, both arms bring a hand to the other arm's skin."""
    joints = physics.controlled_joints
    q = physics.joint_positions()

    def where() -> np.ndarray:
        if patch is None:
            return physics.hand_world_position(hand)
        return physics.hand_position(hand, patch)

    start = where()
    moves = np.zeros(len(joints), dtype=bool)
    for i in range(len(joints)):
        dq = np.zeros(len(joints))
        dq[i] = 1e-4
        physics.set_joint_positions(q + dq)
        moves[i] = np.linalg.norm(where() - start) > 1e-9
    physics.set_joint_positions(q)
    return moves


def reach(
    physics: InfantPhysics,
    u: float,
    v: float,
    height: float,
    hand: str | None = None,
    patch: str | None = None,
    tries: int = 30,
    both_arms: bool = False,
) -> None:
    """Puts ``hand``'s centre at grid point ``(u, v, height)`` of ``patch`` within the joint
    ranges, by damped least squares over the joints that move the hand (``both_arms``: also
    those that move the patch; the others stay), from ``1 + tries`` starting poses; fails if no
    pose gets within 1e-10 m."""
    joints = physics.controlled_joints
    target = np.array([u, v, height])
    own = _hand_joints(physics, hand or physics.hands[0], patch if both_arms else None)
    rest = physics.joint_positions()
    rng = np.random.default_rng(0)
    starts = [np.where(own, 0.5 * (joints.low + joints.high), rest)]
    starts += [np.where(own, rng.uniform(joints.low, joints.high), rest) for _ in range(tries)]
    for q in starts:
        for _ in range(100):
            physics.set_joint_positions(q)
            error = target - physics.hand_position(hand, patch)
            if np.linalg.norm(error) < 1e-10:
                return
            jacobian = np.zeros((3, len(joints)))
            for i in np.flatnonzero(own):
                dq = np.zeros(len(joints))
                dq[i] = 1e-7
                physics.set_joint_positions(q + dq)
                jacobian[:, i] = (physics.hand_position(hand, patch) - (target - error)) / 1e-7
            step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + 1e-8 * np.eye(3), error)
            q = np.clip(q + step, joints.low, joints.high)
    raise AssertionError(f"{hand} cannot reach grid point {(u, v, height)} of {patch}")


def put_hand(
    case: BodyCase,
    env,
    u: float,
    v: float,
    height: float,
    patch: str | None = None,
    resets: int = 30,
) -> str:
    """Places a hand over grid point ``(u, v)`` of ``patch`` at ``height`` with the body's own
    placement (or :func:`reach`), checks it got there and returns which hand. On a body with
    several hands, the first of the hands that can press ``patch`` that gets there, while the
    others keep a pose drawn at reset for which the whole pose is valid and none of them presses
    ``patch`` (``resets`` draws)."""
    physics = env.physics
    if len(physics.hands) == 1:
        (case.place_hand or reach)(physics, u, v, height)
        np.testing.assert_allclose(physics.hand_position(), [u, v, height], atol=1e-9)
        return physics.hands[0]
    target = physics.patch(patch)
    for _ in range(resets):
        env.task.initialize_episode(physics)
        drawn = physics.joint_positions()
        for hand, both_arms in [
            (physics.hands[h], b) for b in (False, True) for h in target.hands
        ]:
            physics.set_joint_positions(drawn)
            try:  # just above the skin, so that the solver's 1e-10 m never puts it below
                lifted = height + (5e-10 if height == 0 else 0.0)
                reach(physics, u, v, lifted, hand, patch, 6, both_arms)
            except AssertionError:
                continue
            pressed = any(
                target.grid.touches(physics.hand_position(other, patch), physics.hand_radius)
                for other in physics.hands
                if other != hand
            )
            if env.task.pose_is_valid(physics) and not pressed:
                np.testing.assert_allclose(
                    physics.hand_position(hand, patch), [u, v, height], atol=1e-9
                )
                return hand
    raise AssertionError(f"no valid pose puts a hand at {(u, v, height)} on {patch}")


def _fingerprint(physics: InfantPhysics) -> tuple:
    model = physics.model.ptr
    arrays = (model.body_pos, model.jnt_range, model.actuator_gear, model.geom_size)
    return (model.nbody, model.njnt, model.ngeom, model.nsite) + tuple(a.tobytes() for a in arrays)


def _lit_by_disk(grid, u: float, v: float, radius: float) -> np.ndarray:
    """The taxels whose centres lie within ``radius`` of ``(u, v)``: the skin's rule."""
    centres_u, centres_v = grid.taxel_centres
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


def _lowest(physics: InfantPhysics) -> float:
    """The lowest hand's height above the skin under it (m)."""
    return min(float(position[2]) for _, position in physics.hands_on_skin())


@bodies
def test_named_accessors_resolve_to_sizes_that_make_a_task(case: BodyCase) -> None:
    physics = tasks.make_physics(case.body)
    model = physics.model.ptr
    joints = physics.controlled_joints
    assert joints.names == case.joints
    assert physics.hands == case.hands
    assert tuple(patch.name for patch in physics.patches) == case.patches
    assert np.all(joints.low < joints.high)
    # A step is a move, smaller than the joint's range.
    assert np.all(joints.step_sizes > 0)
    assert np.all(joints.step_sizes < joints.high - joints.low)
    assert physics.hand_radius > 0
    for patch in physics.patches:
        grid = patch.grid
        assert grid.shape[0] >= 1 and grid.shape[1] >= 1
        np.testing.assert_allclose(np.multiply(grid.pitch, grid.shape), grid.size)
        assert grid.touch_range > 0
        # The sticker fits on every patch; some hand presses each, and none its own limb's.
        assert 0 < 2 * physics.sticker_radius <= min(grid.size)
        assert patch.hands
        for h in patch.hands:
            assert model.geom(physics.hands[h]).bodyid[0] != patch.body_id


@bodies
def test_the_body_includes_the_shared_scene(case: BodyCase) -> None:
    """The cameras videos use, 20 ms per step (50 fps videos), skin and sticker in a rendered
    site group (MuJoCo draws groups 0-2 by default; the scene's sites default to 3)."""
    env = tasks.load(case.task, seed=0)
    model = env.physics.model.ptr
    for camera in ("top", "oblique"):
        model.camera(camera)
    assert env.control_timestep() == pytest.approx(0.02)
    assert model.site("sticker").group[0] < 3
    for patch in case.patches:
        assert model.site(patch).group[0] < 3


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
                    if _lowest(physics) < 0:  # the skin stops it (the next test)
                        physics.set_joint_positions(moved)
                        # on the skin, or (several patches) at the edge of a higher patch
                        assert 0 <= _lowest(physics)
                        assert len(physics.patches) > 1 or _lowest(physics) <= 1e-11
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


skin_pairs = pytest.mark.parametrize(
    "case, patch",
    [
        pytest.param(case, patch, id=f"{case.task}-{patch}")
        for case in CASES
        for patch in case.patches
    ],
)


@skin_pairs
def test_the_skin_stops_a_pressed_hand_and_lets_it_slide(case: BodyCase, patch: str) -> None:
    """A hand pressed on the skin (well inside the workspace) that is pushed further down stops
    on the skin, as the paper's hand stops at height 0, and the rest of the move goes on: no
    action is discarded, the hand never goes below the skin, and it slides over it. The hand's
    own joints move; a body's other hands keep still."""
    env = tasks.load(case.task, seed=0)
    env.reset()
    physics, grid = env.physics, env.physics.patch(patch).grid
    joints = physics.controlled_joints
    rng = np.random.default_rng(0)
    tries = 40 if len(physics.hands) == 1 else 12
    stopped, slid = 0, 0
    for _ in range(tries):
        u, v = rng.uniform(0.3, 0.7) * grid.size[0], rng.uniform(0.3, 0.7) * grid.size[1]
        hand = put_hand(case, env, u, v, 0.0, patch)
        own = _hand_joints(physics, hand)
        for _ in range(5):
            start_q, start = physics.joint_positions(), physics.hand_position(hand, patch)
            action = np.where(own, rng.uniform(-1, 1, len(joints)), 0.0)
            physics.set_joint_positions(
                np.clip(start_q + joints.step_sizes * action, joints.low, joints.high)
            )
            free_height = physics.hand_position(hand, patch)[2]
            # another hand the move takes below its skin (a forearm swung over it) stops it too
            others_sink = any(
                position[2] < 0
                for other, (_, position) in zip(
                    physics.hands, physics.hands_on_skin(), strict=True
                )
                if other != hand
            )
            physics.set_joint_positions(start_q)
            env.step(action)
            if env.task.action_discarded:  # another patch's workspace edge (several patches)
                assert len(physics.patches) > 1
                continue
            height = physics.hand_position(hand, patch)[2]
            # (on a body with several patches, a hand that slid off this one may dip below its
            # plane beside it)
            assert height >= 0 or physics.skin_under(hand)[0] != patch
            if free_height < 0 and not others_sink:  # joint limits do not stop it at the skin
                # (on a body with several patches, another patch over this one may stop it)
                assert height <= 1e-11 or physics.skin_under(hand)[0] != patch
            stopped += height <= 1e-11
            slid += np.hypot(*(physics.hand_position(hand, patch) - start)[:2]) > 1e-4
    assert stopped > tries // 2 and slid > 3.75 * tries, (stopped, slid)


@skin_pairs
def test_a_pressed_hand_lights_its_disk_and_a_raised_one_nothing(
    case: BodyCase, patch: str
) -> None:
    env = tasks.load(case.task, seed=0)
    env.reset()
    physics = env.physics
    grid, radius = physics.patch(patch).grid, physics.hand_radius
    spec = env.observation_spec()[patch]
    for fu, fv in [(0.5, 0.5), (0.27, 0.71)]:
        u, v = fu * grid.size[0], fv * grid.size[1]
        disk = _lit_by_disk(grid, u, v, radius)
        assert disk.sum() == pytest.approx(math.pi * radius**2 / np.prod(grid.pitch), rel=0.15)
        for height, intensity in [(0.0, 1.0), (0.5 * grid.touch_range, 0.5)]:
            put_hand(case, env, u, v, height, patch)
            frame = env.task.get_observation(physics)[patch]
            assert frame.shape == grid.shape == spec.shape and frame.dtype == spec.dtype
            np.testing.assert_array_equal(frame > 0, disk)
            np.testing.assert_allclose(frame[disk], intensity, rtol=1e-5)
        put_hand(case, env, u, v, 1.5 * grid.touch_range, patch)
        assert not env.task.get_observation(physics)[patch].any()
    # Beside the skin's edge, in its plane: nothing (the near edge, or the first edge a hand
    # gets to beside it).
    beside = [
        (0.5 * grid.size[0], -radius - 0.001),
        (0.5 * grid.size[0], grid.size[1] + radius + 0.001),
        (-radius - 0.001, 0.5 * grid.size[1]),
        (grid.size[0] + radius + 0.001, 0.5 * grid.size[1]),
    ]
    for u, v in beside:
        try:
            put_hand(case, env, u, v, 0.0, patch, resets=5)
        except AssertionError:
            continue
        assert not env.task.get_observation(physics)[patch].any()
        break
    else:
        raise AssertionError(f"no hand gets beside an edge of {patch}")


@bodies
def test_a_hand_never_lights_its_own_limb(case: BodyCase) -> None:
    """Held on the skin of its own arm, a hand lights nothing there (a hand cannot touch its
    own forearm); another hand at the same place does."""
    physics = tasks.make_physics(case.body)
    for patch in physics.patches:
        for h, hand in enumerate(physics.hands):
            if h in patch.hands:
                continue
            grid = patch.grid
            world = physics.from_grid(
                np.array([0.5 * grid.size[0], 0.5 * grid.size[1], 0.0]), patch.name
            )
            physics.data.ptr.geom_xpos[physics.model.ptr.geom(hand).id] = world
            assert not physics.touch(sticker_on=False)[patch.name].any()
            physics.set_joint_positions(physics.joint_positions())  # kinematics again


@skin_pairs
def test_the_sticker_attaches_on_the_grid_and_reads_as_a_full_touch(
    case: BodyCase, patch: str
) -> None:
    env = tasks.load(case.task, seed=0)
    env.reset()
    physics, task = env.physics, env.task
    grid, radius = physics.patch(patch).grid, physics.sticker_radius
    model, data = physics.model.ptr, physics.data.ptr
    put_hand(case, env, 0.5 * grid.size[0], 0.5 * grid.size[1], 1.5 * grid.touch_range, patch)
    rng = np.random.default_rng(0)
    for _ in range(30):
        u = rng.uniform(radius, grid.size[0] - radius)
        v = rng.uniform(radius, grid.size[1] - radius)
        task.attach_sticker(physics, position=(u, v), patch=patch)
        assert physics.sticker_patch == patch
        np.testing.assert_allclose(physics.sticker_position(), [u, v])
        # The site is where the task says, just above the skin, and shown.
        su, sv, sw = physics.to_grid(data.site("sticker").xpos, patch)
        np.testing.assert_allclose([su, sv], [u, v], atol=1e-9)
        assert 0 <= sw <= 0.001
        assert model.site("sticker").rgba[3] > 0
        observation = task.get_observation(physics)
        frame = observation[patch]
        np.testing.assert_array_equal(frame == 1.0, _lit_by_disk(grid, u, v, radius))
        assert set(np.unique(frame).tolist()) == {0.0, 1.0}
        for other in case.patches:  # the sticker lights its own patch only
            if other != patch:
                no_sticker = physics.touch(sticker_on=False)[other]
                np.testing.assert_array_equal(observation[other], no_sticker)
        task.detach_sticker(physics)
        assert model.site("sticker").rgba[3] == 0
        assert not task.get_observation(physics)[patch].any()
    with pytest.raises(ValueError, match="not fully on the grid"):
        task.attach_sticker(physics, position=(0.0, 0.0), patch=patch)


@bodies
def test_random_stickers_lie_fully_on_a_patch_drawn_by_area(case: BodyCase) -> None:
    """The caregiver's random place is fully on a patch, each patch drawn in proportion to its
    area (within 4 standard errors over 2,000 draws)."""
    env = tasks.load(case.task, seed=0)
    env.reset()
    physics, radius = env.physics, env.physics.sticker_radius
    counts = dict.fromkeys(case.patches, 0)
    draws = 2000 if len(case.patches) > 1 else 50
    for _ in range(draws):
        env.task.attach_sticker(physics)
        counts[physics.sticker_patch] += 1
        u, v = physics.sticker_position()
        assert physics.patch(physics.sticker_patch).grid.contains(u, v, margin=radius)
    areas = np.array([physics.patch(name).grid.area for name in case.patches])
    expected = draws * areas / areas.sum()
    error = np.sqrt(expected * (1 - areas / areas.sum())) + 1e-12
    assert np.all(np.abs(np.array(list(counts.values())) - expected) <= 4 * error), counts


@skin_pairs
@pytest.mark.parametrize("removal_steps", [None, 3])
def test_removal_after_the_configured_steps_in_reach(
    case: BodyCase, patch: str, removal_steps: int | None
) -> None:
    """A hand on the skin within hand + sticker radius of the sticker's centre removes it on the
    ``removal_steps``-th step; one just out of reach never does. The task names the hand."""
    options = {} if removal_steps is None else {"removal_steps": removal_steps}
    env = tasks.load(case.task, seed=0, **options)
    env.reset()
    physics, task = env.physics, env.task
    grid, n = physics.patch(patch).grid, task.removal_steps
    u, v = 0.5 * grid.size[0], 0.5 * grid.size[1]
    reach_distance = physics.hand_radius + physics.sticker_radius
    assert task.reach_distance(physics) == pytest.approx(reach_distance)
    still = np.zeros(len(physics.controlled_joints))

    put_hand(case, env, u + 1.05 * reach_distance, v, 0.0, patch)
    task.attach_sticker(physics, position=(u, v), patch=patch)
    for _ in range(2 * n):
        env.step(still)
    assert task.sticker_attached and task.steps_in_contact == 0

    hand = put_hand(case, env, u + 0.9 * reach_distance, v, 0.0, patch)
    task.attach_sticker(physics, position=(u, v), patch=patch)
    assert task.hand_nearest_sticker(physics) == hand
    for step in range(1, n):
        frame = env.step(still).observation[patch]
        assert task.sticker_attached and task.steps_in_contact == step
        assert np.all(frame[_lit_by_disk(grid, u, v, physics.sticker_radius)] == 1.0)
    frame = env.step(still).observation[patch]
    assert not task.sticker_attached
    # The n-th observation already shows the skin without the sticker: the hand's disk only.
    hand_u, hand_v, _ = physics.hand_position(hand, patch)
    np.testing.assert_array_equal(
        frame > 0, _lit_by_disk(grid, hand_u, hand_v, physics.hand_radius)
    )


# -- the observation ---------------------------------------------------------------------------


@bodies
def test_observations_meet_a_spec_bounded_by_the_joint_ranges(case: BodyCase) -> None:
    env = tasks.load(case.task, seed=0, attach_step=0, episode_length=200)
    spec = env.observation_spec()
    joints = env.physics.controlled_joints
    assert list(spec) == ["proprioception", *case.patches]
    proprioception = spec["proprioception"]
    assert proprioception.shape == (len(joints),) and proprioception.dtype == np.float32
    np.testing.assert_array_equal(proprioception.minimum, joints.low.astype(np.float32))
    np.testing.assert_array_equal(proprioception.maximum, joints.high.astype(np.float32))
    for patch in env.physics.patches:
        assert spec[patch.name].shape == patch.grid.shape
    rng = np.random.default_rng(0)
    time_step = env.reset()
    while True:
        for name, array in time_step.observation.items():
            assert array.dtype == spec[name].dtype
            spec[name].validate(array)
        if time_step.last():
            break
        time_step = env.step(rng.uniform(-1, 1, len(joints)))
