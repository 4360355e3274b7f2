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
from typing import NamedTuple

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
        # np.minimum/np.maximum on the limits' own arrays rather than np.clip on slices: the
        # same result with less overhead on these few-element arrays, in the task's every step.
        return np.minimum(np.maximum(positions, self._low), self._high)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_low", np.ascontiguousarray(self.ranges[:, 0]))
        object.__setattr__(self, "_high", np.ascontiguousarray(self.ranges[:, 1]))


class _Pressed(NamedTuple):
    """A patch a hand can press, as the placement (:meth:`InfantPhysics._row`) and the
    nearest-patch rule (:meth:`InfantPhysics._nearest`) read it: its index, its site's offset in
    the span of patch sites, its grid corner (m, in the site's frame), its size (m) and its touch
    range (m)."""

    patch: int
    site: int
    corner_u: float
    corner_v: float
    size_u: float
    size_v: float
    touch_range: float


class _Placement(NamedTuple):
    """The hands on the skin at one pose (:meth:`InfantPhysics._place`)."""

    key: tuple  # the pose: the joints' positions and the hands' centres
    positions: list[dict[int, tuple[float, float, float]]]  # [hand][patch it presses]: (u, v, w)
    under: list[int]  # [hand]: the patch under it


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
        self._joints_moving = {
            name: self._joints_above(model, int(model.geom_bodyid[i]))
            for name, i in zip(self.hands, hand_ids, strict=True)
        } | {
            patch.name: self._joints_above(model, int(model.site_bodyid[patch.site_id]))
            for patch in self.patches
        }
        self._patch_index = {patch.name: i for i, patch in enumerate(self.patches)}
        self._pressable = {
            hand: [i for i, patch in enumerate(self.patches) if h in patch.hands]
            for h, hand in enumerate(self.hands)
        }
        for hand, pressable in self._pressable.items():
            if not pressable:
                raise ValueError(
                    f"hand {hand!r} can press no patch of this body (every patch rides on its "
                    "own limb): a body needs skin under each hand"
                )
        self._patch_xpos = [raw.site_xpos[p.site_id] for p in self.patches]
        self._patch_xmat = [raw.site_xmat[p.site_id].reshape(3, 3) for p in self.patches]
        # Grid coordinates are measured from the grid's corner, the site frame from its centre.
        self._patch_corner = [
            np.array([0.5 * s for s in p.grid.size] + [0.0]) for p in self.patches
        ]
        # What _place reads at each pose: the hands' centres and the frames of the sites from the
        # first patch's to the last's (other sites among them are read and not used).
        first, last = self.patches[0].site_id, self.patches[-1].site_id + 1
        self._hand_views = list(self._hand_xpos.values())  # the same views, in hand order
        self._hand_order = {hand: h for h, hand in enumerate(self.hands)}
        self._span_xpos = raw.site_xpos[first:last]
        self._span_xmat = raw.site_xmat[first:last]  # (sites, 9), row-major
        self._pressed = [
            [
                _Pressed(
                    i,
                    self.patches[i].site_id - first,
                    *self._patch_corner[i][:2].tolist(),
                    *self.patches[i].grid.size,
                    self.patches[i].grid.touch_range,
                )
                for i in pressable
            ]
            for pressable in self._pressable.values()
        ]
        self._placement: _Placement | None = None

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

    def _joints_above(self, model: mujoco.MjModel, body: int) -> np.ndarray:
        """Indices (in :attr:`controlled_joints` order) of the controlled joints on the chain
        from the world down to ``body``: the joints that move it."""
        chain = set()
        while body > 0:
            chain.add(body)
            body = int(model.body_parentid[body])
        return np.array(
            [
                i
                for i, name in enumerate(self.controlled_joints.names)
                if int(model.joint(name).bodyid[0]) in chain
            ],
            dtype=int,
        )

    def joints_moving(self, part: str | None = None) -> np.ndarray:
        """Indices, in :attr:`controlled_joints` order, of the controlled joints that move
        ``part``, a hand or a skin patch (default: the body's only hand): the joints on the chain
        from the world down to it. A one-armed body's hand: every controlled joint; its fixed
        forearm's patch: none; on the whole infant, a hand or a patch of an arm: that arm's
        five."""
        if part is None:
            part = self._hand(None)
        try:
            return self._joints_moving[part].copy()
        except KeyError:
            raise ValueError(
                f"no hand or skin patch {part!r}; the body's hands: {list(self.hands)}, "
                f"patches: {list(self._patch_index)}"
            ) from None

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
        i = self._patch_index[self.patch(patch).name]
        row = self._place().positions[self._hand_order[name]]
        if i in row:
            return np.array(row[i])
        return self._grid_position(self._hand_xpos[name], i)  # a patch on the hand's own limb

    def hand_world_position(self, hand: str | None = None) -> np.ndarray:
        """A hand's centre in world coordinates (metres), a copy."""
        return self._hand_xpos[self._hand(hand)].copy()

    def _grid_position(self, world_position: np.ndarray, i: int) -> np.ndarray:
        return (world_position - self._patch_xpos[i]) @ self._patch_xmat[i] + self._patch_corner[i]

    def _place(self) -> _Placement:
        """Every hand's grid coordinates on each patch it can press and the patch under each
        hand (:meth:`_nearest`), at the current pose.

        Kept for the pose it was computed at, which the joints and the hands' centres name: the
        task reads it several times a step (the workspace, the skin's floor, touch, reach), and
        nothing else moves a patch.
        """
        hands = [view.tolist() for view in self._hand_views]
        key = (self._qpos.tobytes(), hands)
        placement = self._placement
        if placement is not None and placement.key == key:
            return placement
        frames = self._span_xpos.tolist(), self._span_xmat.tolist()
        positions = [self._row(h, hand, frames) for h, hand in enumerate(hands)]
        under = [
            self._nearest(row, rule) for row, rule in zip(positions, self._pressed, strict=True)
        ]
        self._placement = _Placement(key, positions, under)
        return self._placement

    def _row(self, h: int, hand: list[float], frames: tuple[list, list]) -> dict[int, tuple]:
        """Hand ``h``, centred at ``hand`` (world, metres), in the grid coordinates ``(u, v, w)``
        of each patch it can press, by patch index; ``frames``: the sites' origins and axes as
        lists.

        The arithmetic is :meth:`to_grid`'s, ``(x - origin) @ xmat + corner``, written out on
        plain floats: on these few numbers several times faster than array operations, and the
        same bits.
        """
        x, y, z = hand
        origins, axes = frames
        row = {}
        for i, site, corner_u, corner_v, *_ in self._pressed[h]:
            ox, oy, oz = origins[site]
            m0, m1, m2, m3, m4, m5, m6, m7, m8 = axes[site]
            dx, dy, dz = x - ox, y - oy, z - oz
            row[i] = (
                dx * m0 + dy * m3 + dz * m6 + corner_u,
                dx * m1 + dy * m4 + dz * m7 + corner_v,
                dx * m2 + dy * m5 + dz * m8 + 0.0,
            )
        return row

    @staticmethod
    def _nearest(row: dict, rule: list[_Pressed]) -> int:
        """Of the patches a hand presses, the one nearest it in-plane (the lowest of equals),
        leaving out those the hand is more than the touch range below (a hand that far under a
        raised arm is under the arm, not in its skin) unless all are.

        ``row``: the hand's ``(u, v, w)`` by patch index; ``rule``: the patches it presses.
        """
        if len(rule) == 1:
            return rule[0].patch
        above = [entry for entry in rule if row[entry.patch][2] >= -entry.touch_range]
        best, best_key = -1, None
        for i, _, _, _, size_u, size_v, _ in above or rule:
            u, v, w = row[i]
            du = -u if u < 0.0 else (u - size_u if u > size_u else 0.0)
            dv = -v if v < 0.0 else (v - size_v if v > size_v else 0.0)
            key = (du * du + dv * dv, w)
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
        h = self._hand_order[self._hand(hand)]
        placement = self._place()
        i = placement.under[h]
        return self.patches[i].name, np.array(placement.positions[h][i])

    def hands_on_skin(self) -> list[tuple[Patch, tuple[float, float, float]]]:
        """:meth:`skin_under` of every hand, in :attr:`hands` order, as ``(patch, (u, v, w))``
        with plain floats."""
        placement = self._place()
        return [
            (self.patches[i], row[i])
            for row, i in zip(placement.positions, placement.under, strict=True)
        ]

    def skin_heights(self, hands: list[int] | None = None) -> list[float]:
        """Each hand's height (m) above the skin under it (:meth:`skin_under`; negative below
        it), in :attr:`hands` order, or of the hands of index ``hands`` only. With ``hands`` it
        places only those hands and only on the patches they press: the skin's floor asks it at
        many trial poses."""
        if hands is None:
            return [position[2] for _, position in self.hands_on_skin()]
        frames = self._span_xpos.tolist(), self._span_xmat.tolist()
        heights = []
        for h in hands:
            row = self._row(h, self._hand_views[h].tolist(), frames)
            heights.append(row[self._nearest(row, self._pressed[h])][2])
        return heights

    def hand_to_sticker_distances(self) -> dict[str, float]:
        """3-D distance (m) from the centre of each hand that can press the sticker's patch to the
        sticker's centre (where it was last placed, on :attr:`sticker_patch`)."""
        i = self._patch_index[self._sticker_patch]
        su, sv = self._sticker_uv.tolist()
        positions = self._place().positions
        distances = {}
        for h in self.patches[i].hands:
            u, v, w = positions[h][i]
            distances[self.hands[h]] = math.sqrt((u - su) ** 2 + (v - sv) ** 2 + w * w)
        return distances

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
        positions = self._place().positions
        sticker = self._sticker_patch if sticker_on else None
        frames = {}
        for i, patch in enumerate(self.patches):
            frames[patch.name] = patch.grid.read(
                [positions[h][i] for h in patch.hands],
                self.hand_radius,
                self._sticker_uv if patch.name == sticker else None,
                self.sticker_radius,
            )
        return frames

    def tactile(self, sticker_on: bool) -> np.ndarray:
        """The tactile frame of the body's only patch (:meth:`touch` gives every patch's)."""
        name = self.patch().name  # (refuses a body with several patches before drawing them)
        return self.touch(sticker_on)[name]
