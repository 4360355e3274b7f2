r"""`InfantPhysics`: the body's MJCF read through named accessors.

Every MJCF index the project uses is resolved here, once, when the model loads; nothing outside
this module indexes MuJoCo arrays by number. A body file is valid when it provides (see
``assets/README.md``):

- **controlled joints**: every actuator drives one limited hinge or slide joint; its ``gear`` is
  the joint's step per unit action (radians or metres per step), its ``ctrlrange`` is [-1, 1];
- **hands**: sphere geoms whose names end in ``_hand`` (``right_hand``, ``left_hand``), all of
  one radius;
- **skin**: one or more patches, box sites with the custom numerics of
  :mod:`~selfprior_mj.body.tactile` (:class:`~selfprior_mj.body.tactile.Patch`);
- a site ``sticker`` (its ``size[0]`` is the sticker's radius), which the caregiver hangs on the
  patch it attaches the sticker to.

Methods that take a ``hand`` or a ``patch`` (by name) default to the body's only one, and say
so when the body has several.

The body is kinematic: the paper moves joints directly and simulates no dynamics, so
:meth:`InfantPhysics.step` recomputes positions (``mj_kinematics``) and advances time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco

from selfprior_mj.body.tactile import Patch, TactileGrid, patches_from_model

__all__ = ["ControlledJoints", "InfantPhysics"]

HAND_SUFFIX = "_hand"
STICKER_SITE = "sticker"

_ONE_DOF_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


@dataclass(frozen=True)
class ControlledJoints:
    """The joints the agent moves, in actuator order, read from the MJCF.

    Arguments:
        names: Joint names.
        qpos_addresses: Index of each joint in ``qpos``.
        ranges: ``(n, 2)`` joint limits (radians for hinges, metres for slides).
        step_sizes: ``(n,)`` change per step at action 1 (the actuator's ``gear``).
    """

    names: tuple[str, ...]
    qpos_addresses: np.ndarray
    ranges: np.ndarray
    step_sizes: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> ControlledJoints:
        """Collects the actuated joints, checking that each can be moved kinematically."""
        if model.nu == 0:
            raise ValueError("the body has no actuators, so no joint is controlled")
        names, addresses, ranges, steps = [], [], [], []
        for i in range(model.nu):
            actuator = model.actuator(i)
            if int(actuator.trntype[0]) != int(mujoco.mjtTrn.mjTRN_JOINT):
                raise ValueError(f"actuator {actuator.name!r} must drive a joint")
            joint = model.joint(int(actuator.trnid[0]))
            if int(joint.type[0]) not in _ONE_DOF_JOINTS:
                raise ValueError(
                    f"actuator {actuator.name!r} drives joint {joint.name!r}, which is not a "
                    "hinge or slide joint"
                )
            if not joint.limited[0]:
                raise ValueError(f"controlled joint {joint.name!r} needs a range")
            if not np.allclose(actuator.ctrlrange, (-1.0, 1.0)):
                raise ValueError(
                    f"actuator {actuator.name!r} needs ctrlrange='-1 1' (its gear is the step "
                    f"size), got {actuator.ctrlrange.tolist()}"
                )
            names.append(joint.name)
            addresses.append(int(joint.qposadr[0]))
            ranges.append(joint.range.copy())
            steps.append(float(actuator.gear[0]))
        if len(set(names)) != len(names):
            raise ValueError(f"a joint is driven by two actuators: {names}")
        return cls(tuple(names), np.array(addresses), np.array(ranges), np.array(steps))

    def __len__(self) -> int:
        return len(self.names)

    @property
    def low(self) -> np.ndarray:
        """Lower joint limits, ``(n,)``."""
        return self.ranges[:, 0]

    @property
    def high(self) -> np.ndarray:
        """Upper joint limits, ``(n,)``."""
        return self.ranges[:, 1]

    def clip(self, positions: np.ndarray) -> np.ndarray:
        """``positions`` clipped to the joint ranges."""
        # np.minimum/np.maximum rather than np.clip: the same result with less overhead on
        # these few-element arrays, which counts in the task's every step.
        return np.minimum(np.maximum(positions, self.ranges[:, 0]), self.ranges[:, 1])


class InfantPhysics(dm_mujoco.Physics):
    """Physics of an infant body with tactile skin.

    Example:
        >>> from selfprior_mj import assets
        >>> physics = InfantPhysics.from_xml_path(assets.path("infant.xml"))
        >>> physics.controlled_joints.names
        ('right_shoulder', 'right_elbow', 'hand_height')
        >>> physics.hands, [patch.name for patch in physics.patches]
        (('right_hand',), ['tactile'])
        >>> physics.tactile_grid.shape
        (80, 30)
    """

    controlled_joints: ControlledJoints
    hands: tuple[str, ...]
    patches: tuple[Patch, ...]
    hand_radius: float
    sticker_radius: float

    def _reload_from_data(self, data: dm_mujoco.wrapper.MjData) -> None:
        super()._reload_from_data(data)
        model = self.model.ptr
        self.controlled_joints = ControlledJoints.from_model(model)
        hand_ids = [
            i
            for i in range(model.ngeom)
            if model.geom(i).name.endswith(HAND_SUFFIX)
            and int(model.geom_type[i]) == int(mujoco.mjtGeom.mjGEOM_SPHERE)
        ]
        if not hand_ids:
            raise ValueError(
                f"the body needs a hand: a sphere geom whose name ends in {HAND_SUFFIX!r} "
                "(e.g. 'right_hand')"
            )
        radii = {float(model.geom_size[i, 0]) for i in hand_ids}
        if len(radii) != 1:
            raise ValueError(f"every hand must have one radius, got {sorted(radii)} m")
        self.hands = tuple(model.geom(i).name for i in hand_ids)
        self.hand_radius = radii.pop()
        self.patches = patches_from_model(model, [int(model.geom_bodyid[i]) for i in hand_ids])
        try:
            sticker = model.site(STICKER_SITE)
        except KeyError:
            raise ValueError(f"the body needs a site {STICKER_SITE!r} (the sticker)") from None
        self.sticker_radius = float(sticker.size[0])
        self._sticker_id = int(sticker.id)
        self._sticker_lift = float(model.site_pos[self._sticker_id, 2])
        self._sticker_alpha = 1.0
        self._sticker_uv = np.full(2, np.nan)
        self._sticker_patch = self.patches[0].name
        # Views into MuJoCo's own arrays (bypassing dm_control's per-access wrappers: this is the
        # environment's hot path). They stay valid as long as `data` lives.
        raw = self.data.ptr
        self._raw_model, self._raw_data = model, raw
        self._timestep = float(model.opt.timestep)
        self._qpos = raw.qpos
        self._qpos_addresses = self.controlled_joints.qpos_addresses
        self._hand_xpos = {
            name: raw.geom_xpos[i] for name, i in zip(self.hands, hand_ids, strict=True)
        }
        self._patch_index = {patch.name: i for i, patch in enumerate(self.patches)}
        self._pressable = {
            hand: [i for i, patch in enumerate(self.patches) if h in patch.hands]
            for h, hand in enumerate(self.hands)
        }
        self._patch_xpos = [raw.site_xpos[p.site_id] for p in self.patches]
        self._patch_xmat = [raw.site_xmat[p.site_id].reshape(3, 3) for p in self.patches]
        # Grid coordinates are measured from the grid's corner, the site frame from its centre.
        self._patch_corner = [
            np.array([0.5 * s for s in p.grid.size] + [0.0]) for p in self.patches
        ]
        # The same, stacked, to place every hand on every patch at once (several hands): views
        # of the sites from the first patch's to the last's (other sites among them are
        # computed and not read) and of every hand.
        first, last = self.patches[0].site_id, self.patches[-1].site_id + 1
        self._span_xpos = raw.site_xpos[first:last]
        self._span_xmat = raw.site_xmat[first:last].reshape(-1, 3, 3)
        self._span_corner = np.zeros((last - first, 3))
        self._span_index = [p.site_id - first for p in self.patches]
        self._span_corner[self._span_index] = self._patch_corner
        self._hand_views = list(self._hand_xpos.values())  # the same views, in hand order
        self._placed = None  # the last pose's hands on patches (_hands_on_patches)
        self._one_and_one = len(self.hands) == 1 and len(self.patches) == 1  # the paper's case

    # -- names ------------------------------------------------------------------------------

    def _only(self, kind: str, names: tuple[str, ...]) -> str:
        if len(names) != 1:
            plural = kind + ("es" if kind.endswith("ch") else "s")
            raise ValueError(f"the body has {len(names)} {plural} {list(names)}: name one")
        return names[0]

    def patch(self, name: str | None = None) -> Patch:
        """The skin patch ``name`` (default: the body's only patch)."""
        if name is None:
            name = self._only("patch", tuple(self._patch_index))
        try:
            return self.patches[self._patch_index[name]]
        except KeyError:
            raise ValueError(
                f"no skin patch {name!r}; the body's patches: {list(self._patch_index)}"
            ) from None

    @property
    def tactile_grid(self) -> TactileGrid:
        """The taxel grid of the body's only patch (see :meth:`patch` for bodies with several)."""
        return self.patch().grid

    def _hand(self, hand: str | None) -> str:
        if hand is None:
            return self._only("hand", self.hands)
        if hand not in self._hand_xpos:
            raise ValueError(f"no hand {hand!r}; the body's hands: {list(self.hands)}")
        return hand

    # -- kinematics -------------------------------------------------------------------------

    def step(self, nstep: int = 1) -> None:
        """Recomputes positions from joint angles and advances time by ``nstep`` timesteps."""
        mujoco.mj_kinematics(self._raw_model, self._raw_data)
        self._raw_data.time += nstep * self._timestep

    def joint_positions(self) -> np.ndarray:
        """Positions of the controlled joints (radians or metres), a copy."""
        return self._qpos[self._qpos_addresses]

    def set_joint_positions(self, positions: np.ndarray) -> None:
        """Writes the controlled joints' positions (not clipped) and recomputes kinematics."""
        self._qpos[self._qpos_addresses] = positions
        mujoco.mj_kinematics(self._raw_model, self._raw_data)

    # -- a patch's frame -------------------------------------------------------------------

    def to_grid(self, world_position: np.ndarray, patch: str | None = None) -> np.ndarray:
        """World position -> grid coordinates ``(u, v, w)`` of ``patch``, in metres (see
        ``tactile``)."""
        return self._grid_position(world_position, self._patch_index[self.patch(patch).name])

    def from_grid(self, grid_position: np.ndarray, patch: str | None = None) -> np.ndarray:
        """Grid coordinates ``(u, v, w)`` of ``patch`` -> world position in metres."""
        i = self._patch_index[self.patch(patch).name]
        local = np.asarray(grid_position, dtype=float) - self._patch_corner[i]
        return self._patch_xpos[i] + self._patch_xmat[i] @ local

    def hand_position(self, hand: str | None = None, patch: str | None = None) -> np.ndarray:
        """A hand's centre in a patch's grid coordinates ``(u, v, w)``: ``w`` is its height above
        that skin."""
        name = self._hand(hand)
        if len(self.hands) == 1:
            return self.to_grid(self._hand_xpos[name], patch)
        positions = self._hands_on_patches()[0]
        return positions[self.hands.index(name), self._patch_index[self.patch(patch).name]].copy()

    def hand_world_position(self, hand: str | None = None) -> np.ndarray:
        """A hand's centre in world coordinates (metres), a copy."""
        return self._hand_xpos[self._hand(hand)].copy()

    def _grid_position(self, world_position: np.ndarray, i: int) -> np.ndarray:
        return (world_position - self._patch_xpos[i]) @ self._patch_xmat[i] + self._patch_corner[i]

    def _hands_on_patches(self) -> tuple[np.ndarray, list]:
        """Every hand's grid coordinates on every patch, ``(hands, patches, 3)``, with the same
        as nested lists and the index of the skin under each hand (:meth:`_nearest`).

        Kept for the pose it was computed at, which the joints and the hands' centres name:
        the task reads them several times a step (the workspace, the skin's floor, touch,
        reach), and nothing else moves a patch.
        """
        key = (self._qpos.tobytes(), *(view.tobytes() for view in self._hand_views))
        if self._placed is not None and self._placed[0] == key:
            return self._placed[1]
        offsets = np.array(self._hand_views)[:, None, None, :] - self._span_xpos[None, :, None, :]
        on_span = (offsets @ self._span_xmat)[:, :, 0, :] + self._span_corner
        positions = on_span[:, self._span_index]
        rows = positions.tolist()
        under = [self._nearest(rows, h) for h in range(len(self.hands))]
        self._placed = (key, (positions, rows, under))
        return self._placed[1]

    def _on_skin(self, hand: str) -> tuple[int, np.ndarray]:
        candidates = self._pressable[hand]
        if len(candidates) == 1:
            return candidates[0], self._grid_position(self._hand_xpos[hand], candidates[0])
        if not candidates:
            raise ValueError(f"hand {hand!r} can press no patch of this body")
        positions, _, under = self._hands_on_patches()
        h = self.hands.index(hand)
        return under[h], positions[h, under[h]].copy()

    def _nearest(self, rows: list, h: int) -> int:
        """Of the patches hand ``h`` presses, the one nearest it in-plane (the lowest of
        equals), leaving out those the hand is more than the touch range below (a hand that
        far under a raised arm is under the arm, not in its skin) unless all are; from
        :meth:`_hands_on_patches` as nested lists (plain floats: on these few numbers, much
        faster than array operations)."""
        candidates = self._pressable[self.hands[h]]
        above = [i for i in candidates if rows[h][i][2] >= -self.patches[i].grid.touch_range]
        best, best_key = -1, None
        for i in above or candidates:
            u, v, w = rows[h][i]
            size_u, size_v = self.patches[i].grid.size
            du = max(-u, u - size_u, 0.0)
            dv = max(-v, v - size_v, 0.0)
            key = (math.hypot(du, dv), w)
            if best_key is None or key < best_key:
                best, best_key = i, key
        return best

    def skin_under(self, hand: str | None = None) -> tuple[str, np.ndarray]:
        """The patch a hand is over and its position there: of the patches the hand can press,
        the one nearest it in the patch's plane (the lowest, among patches it is over), with the
        hand's grid coordinates ``(u, v, w)`` on it. A patch the hand is more than the touch
        range below does not count (the hand is under that limb), unless every patch is so.
        The workspace rule and the skin's floor (``tasks.sticker_reach``) hold a hand to this
        patch."""
        i, position = self._on_skin(self._hand(hand))
        return self.patches[i].name, position

    def hands_on_skin(self) -> list[tuple[Patch, np.ndarray]]:
        """:meth:`skin_under` of every hand, in :attr:`hands` order, as ``(patch, (u, v, w))``."""
        if len(self.hands) == 1:
            i, position = self._on_skin(self.hands[0])
            return [(self.patches[i], position)]
        positions, _, under = self._hands_on_patches()
        return [(self.patches[i], positions[h, i].copy()) for h, i in enumerate(under)]

    # -- the sticker (its attached/detached state belongs to the task) ----------------------

    @property
    def sticker_patch(self) -> str:
        """The patch the sticker was last placed on."""
        return self._sticker_patch

    def sticker_position(self) -> np.ndarray:
        """Sticker centre ``(u, v)`` on its patch (:attr:`sticker_patch`), in grid coordinates,
        where it was last placed (its height is 0; the site's small lift off the surface keeps it
        visible in renders)."""
        return self._sticker_uv.copy()

    def place_sticker(
        self, u: float, v: float, visible: bool = True, patch: str | None = None
    ) -> None:
        """Moves the sticker site to ``(u, v)`` on ``patch`` and shows or hides it.

        The site is hung on the patch's body (``site_bodyid``, which kinematics reads each step),
        at the patch's orientation, so that it rides with the skin it is on.
        """
        target = self.patch(patch)
        i = self._patch_index[target.name]
        model = self._raw_model
        world = self.from_grid(np.array([u, v, 0.0]), target.name)
        body_pos = self._raw_data.xpos[target.body_id]
        body_rot = self._raw_data.xmat[target.body_id].reshape(3, 3)
        local = (world - body_pos) @ body_rot
        if len(self.patches) > 1 or target.body_id != int(model.site_bodyid[self._sticker_id]):
            # the patch's normal, in the body's frame, lifts the site off the skin
            local = local + self._sticker_lift * (body_rot.T @ self._patch_xmat[i][:, 2])
            rotation = body_rot.T @ self._patch_xmat[i]
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, rotation.reshape(-1))
            model.site_bodyid[self._sticker_id] = target.body_id
            model.site_quat[self._sticker_id] = quat
        else:
            local[2] = self._sticker_lift  # keep the site's lift off the skin
        model.site_pos[self._sticker_id] = local
        self._sticker_uv = np.array([u, v], dtype=float)
        self._sticker_patch = target.name
        self.show_sticker(visible)
        mujoco.mj_kinematics(model, self._raw_data)

    def show_sticker(self, visible: bool) -> None:
        """Shows or hides the sticker in renders (it never collides)."""
        self._raw_model.site_rgba[self._sticker_id, 3] = self._sticker_alpha if visible else 0.0

    # -- touch ------------------------------------------------------------------------------

    def touch(self, sticker_on: bool) -> dict[str, np.ndarray]:
        """Every patch's tactile frame for the current pose, by patch name: float32 of the
        patch's shape in [0, 1], pressed by the hands that can press it and by the sticker on
        its patch."""
        if self._one_and_one:  # the same frame, without the general case's bookkeeping
            patch = self.patches[0]
            return {
                patch.name: patch.grid.read(
                    self._grid_position(self._hand_views[0], 0),
                    self.hand_radius,
                    self._sticker_uv if sticker_on else None,
                    self.sticker_radius,
                )
            }
        frames = {}
        several = self._hands_on_patches()[1] if len(self.hands) > 1 else None
        for i, patch in enumerate(self.patches):
            if several is None:
                hands = [self._grid_position(self._hand_views[h], i) for h in patch.hands]
            else:
                hands = [several[h][i] for h in patch.hands]
            sticker = (
                self._sticker_uv if sticker_on and patch.name == self._sticker_patch else None
            )
            frames[patch.name] = patch.grid.read(
                hands[0] if len(hands) == 1 else hands,
                self.hand_radius,
                sticker,
                self.sticker_radius,
            )
        return frames

    def tactile(self, sticker_on: bool) -> np.ndarray:
        """The tactile frame of the body's only patch (:meth:`touch` gives every patch's)."""
        sticker = self._sticker_uv if sticker_on else None
        return self.tactile_grid.read(
            self.hand_position(), self.hand_radius, sticker, self.sticker_radius
        )
