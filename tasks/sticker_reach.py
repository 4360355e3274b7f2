r"""The sticker-reaching task of the paper's continuous environment (§4.2).

A caregiver may attach a sticker to the infant's tactile left forearm; the sticker comes off when
the right hand's centre stays within the sum of the two radii of it for 10 consecutive steps.
There is no reward: whatever the agent does, it does from its own drive (the self-prior).

The task reads everything body-specific from the MJCF through
:class:`~selfprior_mj.body.InfantPhysics` (controlled joints and their step sizes, the tactile
grid, the hand and sticker radii), so a body with more joints needs no change here.

Step timing. The observation after ``t`` steps is "time ``t``" (``t = 0`` from ``reset``). With
``attach_step = k`` the sticker is attached when time ``k`` is reached, so the observation at time
``k`` is the first to show it (``k = 0``: from the first observation). A time counts towards
removal when the hand is within reach of an attached sticker at it; the count starts with the
first time after attachment and the sticker is gone from the observation of the ``n``-th
consecutive such time (``removal_steps = n``).

A *phantom* caregiver (``phantom=True``, an evaluation control) goes through the same motions
with no sticker: the place is drawn from the same random stream at the same time and counts for
reach and removal as a sticker would, but the skin never feels it and renders never show it. A
policy's rates against a phantom are how often its own resting and wandering "reach".
"""

from __future__ import annotations

import collections
import math

import numpy as np
from dm_control.suite import base
from dm_env import specs

from selfprior_mj.body import InfantPhysics

__all__ = ["StickerReach"]

_DEFAULT_EPISODE_LENGTH = 1000
_WORKSPACE_MARGIN = 0.015  # m, the paper's "within 15 mm of the forearm's surface"
_REMOVAL_STEPS = 10
_MAX_POSE_DRAWS = 100_000
_SKIN_TOLERANCE = 1e-11  # m: a hand stopped on the skin rests this close above it (reads 1)
_BELOW_SKIN = -1e-12  # m: a hand centre lower than this is below the skin (rounding aside)


def _stop_on_the_skin(physics: InfantPhysics, previous: np.ndarray, step: np.ndarray) -> None:
    """The skin is a floor: a step that would take the hand below it stops the hand's descent on
    it and keeps the rest of the move.

    The paper's body has this from its pseudo-z joint, whose lower limit (height 0, §4.2) clips
    the step as any joint limit does, while the shoulder and elbow move on. A body whose hand
    height comes from several joints has no such limit, and discarding the whole action (the
    workspace rule) would freeze a hand that presses on the skin. So the joints whose own move
    lowers the hand take a common fraction of their move, the largest that keeps the hand on or
    above the skin (found by false position, to within :data:`_SKIN_TOLERANCE`); the other
    joints take their full move. If the others alone take the hand below the skin, the pose is
    left below it and the workspace rule discards the action.
    """
    joints = physics.controlled_joints
    height = float(physics.hand_position()[2])

    def height_at(positions: np.ndarray) -> float:
        physics.set_joint_positions(positions)
        return float(physics.hand_position()[2])

    start = height_at(previous)
    lowering = np.zeros(len(step), dtype=bool)
    for i in range(len(step)):
        alone = previous.copy()
        alone[i] += step[i]
        lowering[i] = height_at(joints.clip(alone)) < start
    keep, scale = np.where(lowering, 0.0, step), np.where(lowering, step, 0.0)
    low, high = 0.0, 1.0  # fractions of the lowering move: height(low) >= 0 > height(high)
    h_low, h_high = height_at(joints.clip(previous + keep)), height
    if h_low < 0.0:
        return
    for _ in range(60):
        if h_low <= _SKIN_TOLERANCE:
            break
        t = low + (high - low) * h_low / (h_low - h_high)
        t = min(max(t, low + 1e-3 * (high - low)), high - 1e-3 * (high - low))
        h = height_at(joints.clip(previous + keep + t * scale))
        if h >= 0.0:
            low, h_low = t, h
        else:
            high, h_high = t, h
    height_at(joints.clip(previous + keep + low * scale))


class StickerReach(base.Task):
    """Reach for and remove a sticker on the left forearm, with no reward.

    Arguments:
        attach_step: Time at which the caregiver attaches a sticker at a random place fully on
            the grid; ``None`` never, ``0`` from the first observation.
        episode_length: Steps per episode (1000 in the paper).
        workspace_margin: Largest in-plane distance (m) from the hand centre to the sensor
            surface; an action that would take the hand further is discarded (15 mm).
        removal_steps: Consecutive steps within reach that remove the sticker (10).
        phantom: Attach an invisible, unfelt sticker instead (an evaluation control; see the
            module docstring).
        sticker_position: Where the caregiver attaches the sticker, ``(along, across)`` in
            metres in grid coordinates (:meth:`attach_sticker`); ``None``: a random place fully
            on the grid, drawn at each attachment.
        reattach_after: Steps after each removal at which the caregiver attaches the sticker
            again at the place it came off (the continuous analogue of §4.1's sticker that stays
            at one place); ``None``: never.
        random: Seed or ``numpy.random.RandomState``; all of the task's randomness comes from it.
    """

    def __init__(
        self,
        attach_step: int | None = None,
        episode_length: int = _DEFAULT_EPISODE_LENGTH,
        workspace_margin: float = _WORKSPACE_MARGIN,
        removal_steps: int = _REMOVAL_STEPS,
        phantom: bool = False,
        sticker_position: tuple[float, float] | None = None,
        reattach_after: int | None = None,
        random: int | np.random.RandomState | None = None,
    ) -> None:
        if attach_step is not None and (not _is_int(attach_step) or attach_step < 0):
            raise ValueError(f"attach_step must be None or an integer >= 0, got {attach_step!r}")
        if not _is_int(episode_length) or episode_length < 1:
            raise ValueError(f"episode_length must be an integer >= 1, got {episode_length!r}")
        if not _is_int(removal_steps) or removal_steps < 1:
            raise ValueError(f"removal_steps must be an integer >= 1, got {removal_steps!r}")
        if reattach_after is not None and (not _is_int(reattach_after) or reattach_after < 1):
            raise ValueError(
                f"reattach_after must be None or an integer >= 1 step, got {reattach_after!r}"
            )
        if sticker_position is not None:
            sticker_position = tuple(float(x) for x in sticker_position)
            if len(sticker_position) != 2:
                raise ValueError(
                    "sticker_position must be (along, across) in metres, got "
                    f"{len(sticker_position)} values"
                )
        if not (isinstance(workspace_margin, (int, float)) and workspace_margin >= 0):
            raise ValueError(f"workspace_margin must be >= 0 metres, got {workspace_margin!r}")
        super().__init__(random=random)
        self.attach_step = attach_step
        self.episode_length = int(episode_length)
        self.workspace_margin = float(workspace_margin)
        self.removal_steps = int(removal_steps)
        self.phantom = bool(phantom)
        self.sticker_position = sticker_position
        self.reattach_after = reattach_after
        self._time = 0
        self._place: tuple[float, float] | None = None
        self._removed_at: int | None = None
        self._sticker_attached = False
        self._steps_in_contact = 0
        self._action_discarded = False

    # -- episode ----------------------------------------------------------------------------

    def initialize_episode(self, physics: InfantPhysics) -> None:
        """Draws a random valid pose (uniform in joint space, rejecting invalid poses)."""
        joints = physics.controlled_joints
        for _ in range(_MAX_POSE_DRAWS):
            physics.set_joint_positions(self.random.uniform(joints.low, joints.high))
            if self.pose_is_valid(physics):
                break
        else:
            raise RuntimeError(
                f"no valid pose in {_MAX_POSE_DRAWS} draws: the hand's workspace does not come "
                f"within {self.workspace_margin * 1e3:.1f} mm of the tactile grid"
            )
        if self.sticker_position is not None:
            self._check_on_grid(physics, *self.sticker_position)
        self._time = 0
        self._action_discarded = False
        self.detach_sticker(physics)
        self._removed_at = None
        if self.attach_step == 0:
            self.attach_sticker(physics, self.sticker_position)
        # No delegation to base.Task.initialize_episode: it only recolours geoms by reward, by
        # calling after_step, which here would advance time.

    def before_step(self, action: np.ndarray, physics: InfantPhysics) -> None:
        """Moves the controlled joints by ``step_size * clip(action, -1, 1)``, clipped to their
        ranges; the skin stops a hand that would go below it (:func:`_stop_on_the_skin`); if the
        step would take the hand out of the workspace, keeps the previous pose (§4.2)."""
        joints = physics.controlled_joints
        action = np.asarray(action, dtype=float)
        if action.shape != (len(joints),):
            raise ValueError(
                f"action must have shape ({len(joints)},) for joints {joints.names}, "
                f"got {action.shape}"
            )
        if not np.isfinite(action).all():
            raise ValueError(f"action must be finite, got {action}")
        previous = physics.joint_positions()
        step = joints.step_sizes * np.minimum(np.maximum(action, -1.0), 1.0)
        physics.set_joint_positions(joints.clip(previous + step))
        if physics.hand_position()[2] < _BELOW_SKIN:
            _stop_on_the_skin(physics, previous, step)
        self._action_discarded = not self.pose_is_valid(physics)
        if self._action_discarded:
            physics.set_joint_positions(previous)

    def after_step(self, physics: InfantPhysics) -> None:
        """Advances time, counts steps within reach of the sticker, removes or attaches it."""
        self._time += 1
        if self._sticker_attached:
            within = self.hand_to_sticker_distance(physics) <= self.reach_distance(physics)
            self._steps_in_contact = self._steps_in_contact + 1 if within else 0
            if self._steps_in_contact >= self.removal_steps:
                self.detach_sticker(physics)
                self._removed_at = self._time
        if self.attach_step is not None and self._time == self.attach_step:
            self.attach_sticker(physics, self.sticker_position)
        elif (
            self.reattach_after is not None
            and self._removed_at is not None
            and self._time == self._removed_at + self.reattach_after
        ):
            self.attach_sticker(physics, self._place)

    # -- observation, reward, termination ---------------------------------------------------

    def get_observation(self, physics: InfantPhysics) -> collections.OrderedDict:
        """``proprioception``: the controlled joints' positions (rad, rad, m for the paper's body);
        ``tactile``: the taxel grid in [0, 1]. Both float32."""
        return collections.OrderedDict(
            proprioception=physics.joint_positions().astype(np.float32),
            tactile=physics.tactile(self._sticker_attached and not self.phantom),
        )

    def observation_spec(self, physics: InfantPhysics) -> collections.OrderedDict:
        """Bounded specs: joint ranges for proprioception, [0, 1] for touch."""
        joints = physics.controlled_joints
        return collections.OrderedDict(
            proprioception=specs.BoundedArray(
                (len(joints),),
                np.float32,
                joints.ranges[:, 0].astype(np.float32),
                joints.ranges[:, 1].astype(np.float32),
                name="proprioception",
            ),
            tactile=specs.BoundedArray(
                physics.tactile_grid.shape, np.float32, 0.0, 1.0, name="tactile"
            ),
        )

    def get_reward(self, physics: InfantPhysics) -> float:
        """Always 0.0: the task defines no reward. The agent's drive is intrinsic (expected free
        energy under its self-prior), and rewarding reaching would defeat the experiment."""
        return 0.0

    def get_termination(self, physics: InfantPhysics) -> float | None:
        """Ends the episode (discount 1: a time limit, not a terminal state) after
        ``episode_length`` steps. Removing the sticker does not end it."""
        return 1.0 if self._time >= self.episode_length else None

    # -- the caregiver ----------------------------------------------------------------------

    def attach_sticker(
        self, physics: InfantPhysics, position: tuple[float, float] | None = None
    ) -> None:
        """Attaches the sticker at ``position = (along, across)`` in metres in grid coordinates
        (from the grid's corner; see :mod:`selfprior_mj.body.tactile`), or at a random place
        fully on the grid when ``None``."""
        grid, radius = physics.tactile_grid, physics.sticker_radius
        if position is None:
            position = (
                self.random.uniform(radius, grid.size[0] - radius),
                self.random.uniform(radius, grid.size[1] - radius),
            )
        u, v = (float(x) for x in position)
        self._check_on_grid(physics, u, v)
        physics.place_sticker(u, v, visible=not self.phantom)
        self._place = (u, v)
        self._sticker_attached = True
        self._steps_in_contact = 0

    @staticmethod
    def _check_on_grid(physics: InfantPhysics, u: float, v: float) -> None:
        grid, radius = physics.tactile_grid, physics.sticker_radius
        if not grid.contains(u, v, margin=radius):
            raise ValueError(
                f"sticker at (along, across) = ({u:.4f}, {v:.4f}) m is not fully on the grid: "
                f"its centre must lie in [{radius}, {grid.size[0] - radius:.4f}] x "
                f"[{radius}, {grid.size[1] - radius:.4f}] m"
            )

    def detach_sticker(self, physics: InfantPhysics) -> None:
        """Removes the sticker (if any)."""
        physics.show_sticker(False)
        self._sticker_attached = False
        self._steps_in_contact = 0

    @property
    def sticker_attached(self) -> bool:
        """Whether a sticker is on the skin now."""
        return self._sticker_attached

    # -- geometry rules and evaluation-only quantities (never part of the observation) ------

    def pose_is_valid(self, physics: InfantPhysics) -> bool:
        """The hand centre lies within ``workspace_margin`` of the sensor surface (in its plane)
        and not below it."""
        u, v, w = physics.hand_position().tolist()
        grid = physics.tactile_grid
        return w >= _BELOW_SKIN and grid.distance_to_surface(u, v) <= self.workspace_margin + 1e-12

    def reach_distance(self, physics: InfantPhysics) -> float:
        """Hand and sticker touch when their centres are this close (m): the sum of the radii."""
        return physics.hand_radius + physics.sticker_radius

    def hand_to_sticker_distance(self, physics: InfantPhysics) -> float:
        """3-D distance (m) from the hand centre to the sticker centre; ``nan`` with no sticker."""
        if not self._sticker_attached:
            return math.nan
        u, v, w = physics.hand_position().tolist()
        su, sv = physics.sticker_position().tolist()
        return math.sqrt((u - su) ** 2 + (v - sv) ** 2 + w * w)

    @property
    def steps_in_contact(self) -> int:
        """Consecutive steps, up to now, with the hand within reach of the sticker."""
        return self._steps_in_contact

    @property
    def time(self) -> int:
        """Steps taken since the episode's first observation."""
        return self._time

    @property
    def action_discarded(self) -> bool:
        """Whether the last action was discarded by the workspace rule."""
        return self._action_discarded

    def info(self, physics: InfantPhysics) -> dict:
        """Evaluation-only state, for logging and figures. Agents must not train on it."""
        hand = physics.hand_position()
        return {
            "time": self._time,
            "sticker_attached": self._sticker_attached,
            "sticker_position": (
                physics.sticker_position().tolist() if self._sticker_attached else None
            ),
            "hand_position": hand.tolist(),
            "hand_on_grid": bool(physics.tactile_grid.contains(hand[0], hand[1])),
            "hand_touching": physics.tactile_grid.touches(hand, physics.hand_radius),
            "hand_to_sticker_distance": self.hand_to_sticker_distance(physics),
            "steps_in_contact": self._steps_in_contact,
            "action_discarded": self._action_discarded,
        }


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)
