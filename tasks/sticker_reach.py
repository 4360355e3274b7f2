r"""The sticker-reaching task of the paper's continuous environment (§4.2).

A caregiver may attach a sticker to the infant's skin (the tactile left forearm of the paper's
body; any patch of a body with several, drawn in proportion to its area); the sticker comes off
when a hand's centre stays within the sum of the two radii of it for 10 consecutive steps (on a
body with two hands, either hand, or one after the other). There is no reward: whatever the
agent does, it does from its own drive (the self-prior).

Every hand is held to the skin under it (:meth:`~selfprior_mj.body.InfantPhysics.skin_under`:
of the patches it can press, the one nearest it in the patch's plane): within the workspace
margin of that patch (the paper's 15 mm) and not below it. On the paper's body, one hand over
one patch, these are §4.2's rules as they were.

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
_FALSE_POSITION_STEPS = 12  # then bisection (see _stop_on_the_skin)
_EDGE_FRACTION = 1e-6  # of the lowering move: how close to a patch's edge a hand stops


def _stop_on_the_skin(physics: InfantPhysics, previous: np.ndarray, step: np.ndarray) -> None:
    """The skin is a floor: a step that would take a hand below the skin under it stops that
    hand's descent on it and keeps the rest of the move.

    The paper's body has this from its pseudo-z joint, whose lower limit (height 0, §4.2) clips
    the step as any joint limit does, while the shoulder and elbow move on. A body whose hand
    height comes from several joints has no such limit, and discarding the whole action (the
    workspace rule) would freeze a hand that presses on the skin. So the joints whose own move
    lowers the hand take a common fraction of their move, the largest that keeps the hand on or
    above the skin (found by false position, to within :data:`_SKIN_TOLERANCE`, then by
    bisection where the height steps: a hand meeting the edge of a higher patch stops there, to
    within :data:`_EDGE_FRACTION` of the move); the other joints take their full move. If the
    others alone take the hand below the skin, the pose is left below it and the workspace rule
    discards the action. With several hands, the height is that of the lowest of the hands the
    step takes below their skin; a hand the step leaves above its skin does not stop the others.
    """
    joints = physics.controlled_joints
    sinking = [i for i, height in enumerate(physics.skin_heights()) if height < _BELOW_SKIN]
    height = min(physics.skin_heights(sinking))

    def height_at(positions: np.ndarray) -> float:
        physics.set_joint_positions(positions)
        return min(physics.skin_heights(sinking))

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
    for iteration in range(60):
        # on the skin; or the bracket closed on a step in the height (a hand crossing the edge
        # of a higher patch, where the skin under it changes: the edge stops it)
        if h_low <= _SKIN_TOLERANCE:
            break
        if iteration < _FALSE_POSITION_STEPS:
            t = low + (high - low) * h_low / (h_low - h_high)
            t = min(max(t, low + 1e-3 * (high - low)), high - 1e-3 * (high - low))
        elif high - low < _EDGE_FRACTION:
            break
        else:  # false position crawls towards a step: halve the bracket instead
            t = 0.5 * (low + high)
        h = height_at(joints.clip(previous + keep + t * scale))
        if h >= 0.0:
            low, h_low = t, h
        else:
            high, h_high = t, h
    height_at(joints.clip(previous + keep + low * scale))


def _clearance(on_skin: list) -> float:
    """The lowest hand's height above the skin under it (m), negative when a hand is below it;
    ``on_skin``: :meth:`~selfprior_mj.body.InfantPhysics.hands_on_skin`."""
    return min(position[2] for _, position in on_skin)


class StickerReach(base.Task):
    """Reach for and remove a sticker on the skin, with no reward.

    Arguments:
        attach_step: Time at which the caregiver attaches a sticker at a random place fully on
            a patch (:meth:`attach_sticker`); ``None`` never, ``0`` from the first observation.
        episode_length: Steps per episode (1000 in the paper).
        workspace_margin: Largest in-plane distance (m) from a hand centre to the skin under it;
            an action that would take a hand further is discarded (15 mm).
        removal_steps: Consecutive steps within reach that remove the sticker (10).
        phantom: Attach an invisible, unfelt sticker instead (an evaluation control; see the
            module docstring).
        sticker_position: Where the caregiver attaches the sticker, ``(along, across)`` in
            metres in grid coordinates of ``sticker_patch`` (:meth:`attach_sticker`); ``None``:
            a random place fully on a patch, drawn at each attachment.
        sticker_patch: The patch of ``sticker_position`` (a name of ``physics.patches``);
            needed only on a body with several patches.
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
        sticker_patch: str | None = None,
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
        if sticker_patch is not None and sticker_position is None:
            raise ValueError("sticker_patch names the patch of sticker_position; give both")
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
        self.sticker_patch = sticker_patch
        self._time = 0
        self._place: tuple[str, float, float] | None = None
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
                f"within {self.workspace_margin * 1e3:.1f} mm of the skin"
            )
        if self.sticker_position is not None:
            self._check_on_grid(physics, physics.patch(self.sticker_patch), *self.sticker_position)
        self._time = 0
        self._action_discarded = False
        self.detach_sticker(physics)
        self._removed_at = None
        if self.attach_step == 0:
            self.attach_sticker(physics, self.sticker_position, self.sticker_patch)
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
        if not all(map(math.isfinite, action.tolist())):  # (cheaper than numpy's on a few)
            raise ValueError(f"action must be finite, got {action}")
        previous = physics.joint_positions()
        step = joints.step_sizes * np.minimum(np.maximum(action, -1.0), 1.0)
        physics.set_joint_positions(joints.clip(previous + step))
        on_skin = physics.hands_on_skin()
        if _clearance(on_skin) < _BELOW_SKIN:
            _stop_on_the_skin(physics, previous, step)
            on_skin = physics.hands_on_skin()
        self._action_discarded = not self._on_workspace(on_skin)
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
            self.attach_sticker(physics, self.sticker_position, self.sticker_patch)
        elif (
            self.reattach_after is not None
            and self._removed_at is not None
            and self._time == self._removed_at + self.reattach_after
        ):
            patch, u, v = self._place
            self.attach_sticker(physics, (u, v), patch)

    # -- observation, reward, termination ---------------------------------------------------

    def get_observation(self, physics: InfantPhysics) -> collections.OrderedDict:
        """``proprioception``: the controlled joints' positions (rad, rad, m for the paper's body);
        then one taxel grid in [0, 1] per skin patch, keyed by the patch's name (``tactile`` on
        the paper's body). All float32."""
        observation = collections.OrderedDict(
            proprioception=physics.joint_positions().astype(np.float32)
        )
        observation.update(physics.touch(self._sticker_attached and not self.phantom))
        return observation

    def observation_spec(self, physics: InfantPhysics) -> collections.OrderedDict:
        """Bounded specs: joint ranges for proprioception, [0, 1] for each patch's touch."""
        joints = physics.controlled_joints
        spec = collections.OrderedDict(
            proprioception=specs.BoundedArray(
                (len(joints),),
                np.float32,
                joints.ranges[:, 0].astype(np.float32),
                joints.ranges[:, 1].astype(np.float32),
                name="proprioception",
            )
        )
        for patch in physics.patches:
            spec[patch.name] = specs.BoundedArray(
                patch.grid.shape, np.float32, 0.0, 1.0, name=patch.name
            )
        return spec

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
        self,
        physics: InfantPhysics,
        position: tuple[float, float] | None = None,
        patch: str | None = None,
    ) -> None:
        """Attaches the sticker at ``position = (along, across)`` in metres in grid coordinates
        of ``patch`` (from the grid's corner; see :mod:`selfprior_mj.body.tactile`), or at a
        random place fully on the skin when ``None``: a patch drawn in proportion to its area
        (no draw on a body with one patch), then a place fully on it."""
        radius = physics.sticker_radius
        if position is None:
            patches = physics.patches
            if len(patches) == 1:
                target = patches[0]
            else:
                areas = np.array([p.grid.area for p in patches])
                target = patches[int(self.random.choice(len(patches), p=areas / areas.sum()))]
            grid = target.grid
            position = (
                self.random.uniform(radius, grid.size[0] - radius),
                self.random.uniform(radius, grid.size[1] - radius),
            )
        else:
            target = physics.patch(patch)
        u, v = (float(x) for x in position)
        self._check_on_grid(physics, target, u, v)
        physics.place_sticker(u, v, visible=not self.phantom, patch=target.name)
        self._place = (target.name, u, v)
        self._sticker_attached = True
        self._steps_in_contact = 0

    @staticmethod
    def _check_on_grid(physics: InfantPhysics, patch, u: float, v: float) -> None:
        grid, radius = patch.grid, physics.sticker_radius
        if not grid.contains(u, v, margin=radius):
            raise ValueError(
                f"sticker at (along, across) = ({u:.4f}, {v:.4f}) m is not fully on the grid of patch "
                f"{patch.name!r}: its centre must lie in [{radius}, "
                f"{grid.size[0] - radius:.4f}] x [{radius}, {grid.size[1] - radius:.4f}] m"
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
        """Every hand centre lies within ``workspace_margin`` of the skin under it (in that
        patch's plane) and not below it."""
        return self._on_workspace(physics.hands_on_skin())

    def _on_workspace(self, on_skin: list) -> bool:
        limit = self.workspace_margin + 1e-12
        for patch, (u, v, w) in on_skin:
            if w < _BELOW_SKIN or patch.grid.distance_to_surface(u, v) > limit:
                return False
        return True

    def reach_distance(self, physics: InfantPhysics) -> float:
        """Hand and sticker touch when their centres are this close (m): the sum of the radii."""
        return physics.hand_radius + physics.sticker_radius

    def hand_to_sticker_distance(self, physics: InfantPhysics) -> float:
        """3-D distance (m) from the nearest hand's centre to the sticker centre; ``nan`` with no
        sticker."""
        if not self._sticker_attached:
            return math.nan
        return min(physics.hand_to_sticker_distances().values(), default=math.inf)

    def hand_nearest_sticker(self, physics: InfantPhysics) -> str | None:
        """The hand nearest the attached sticker (the one that reaches, when one does); ``None``
        with no sticker."""
        if not self._sticker_attached:
            return None
        distances = physics.hand_to_sticker_distances()
        return min(distances, key=distances.get) if distances else None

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
        """Evaluation-only state, for logging and figures. Agents must not train on it.

        ``hand_position``, ``hand_on_grid`` and ``hand_touching`` are those of the first hand
        on the skin under it; ``hands`` gives each hand's (``patch``, ``position``,
        ``on_grid``, ``touching``)."""
        hands = {}
        for hand in physics.hands:
            name, position = physics.skin_under(hand)
            grid = physics.patch(name).grid
            hands[hand] = {
                "patch": name,
                "position": position.tolist(),
                "on_grid": bool(grid.contains(position[0], position[1])),
                "touching": grid.touches(position, physics.hand_radius),
            }
        first = hands[physics.hands[0]]
        return {
            "time": self._time,
            "sticker_attached": self._sticker_attached,
            "sticker_patch": physics.sticker_patch if self._sticker_attached else None,
            "sticker_position": (
                physics.sticker_position().tolist() if self._sticker_attached else None
            ),
            "hand_position": first["position"],
            "hand_on_grid": first["on_grid"],
            "hand_touching": first["touching"],
            "hands": hands,
            "hand_nearest_sticker": self.hand_nearest_sticker(physics),
            "hand_to_sticker_distance": self.hand_to_sticker_distance(physics),
            "steps_in_contact": self._steps_in_contact,
            "action_discarded": self._action_discarded,
        }


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)
