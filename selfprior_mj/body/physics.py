r"""`InfantPhysics`: the body's MJCF read through named accessors.

Every MJCF index the project uses is resolved here, once, when the model loads; nothing outside
this module indexes MuJoCo arrays by number. A body file is valid when it provides (see
``assets/README.md``):

- **controlled joints**: every actuator drives one limited hinge or slide joint; its ``gear`` is
  the joint's step per unit action (radians or metres per step), its ``ctrlrange`` is [-1, 1];
- a sphere geom ``right_hand`` (the hand's centre and radius);
- a box site ``tactile_grid`` with the custom numerics of :class:`~selfprior_mj.body.TactileGrid`;
- a site ``sticker`` (its ``size[0]`` is the sticker's radius).

The body is kinematic: the paper moves joints directly and simulates no dynamics, so
:meth:`InfantPhysics.step` recomputes positions (``mj_kinematics``) and advances time.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco

from selfprior_mj.body.tactile import GRID_SITE, TactileGrid

__all__ = ["ControlledJoints", "InfantPhysics"]

HAND_GEOM = "right_hand"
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
    """Physics of an infant body with a tactile forearm.

    Example:
        >>> from selfprior_mj import assets
        >>> physics = InfantPhysics.from_xml_path(assets.path("infant.xml"))
        >>> physics.controlled_joints.names
        ('right_shoulder', 'right_elbow', 'hand_height')
        >>> physics.tactile_grid.shape
        (80, 30)
    """

    controlled_joints: ControlledJoints
    tactile_grid: TactileGrid
    hand_radius: float
    sticker_radius: float

    def _reload_from_data(self, data: dm_mujoco.wrapper.MjData) -> None:
        super()._reload_from_data(data)
        model = self.model.ptr
        self.controlled_joints = ControlledJoints.from_model(model)
        self.tactile_grid = TactileGrid.from_model(model)
        try:
            hand = model.geom(HAND_GEOM)
            sticker = model.site(STICKER_SITE)
        except KeyError as err:
            raise ValueError(
                f"the body needs a sphere geom {HAND_GEOM!r} and a site {STICKER_SITE!r}: {err}"
            ) from None
        if int(hand.type[0]) != int(mujoco.mjtGeom.mjGEOM_SPHERE):
            raise ValueError(f"geom {HAND_GEOM!r} must be a sphere")
        self.hand_radius = float(hand.size[0])
        self.sticker_radius = float(sticker.size[0])
        self._sticker_id = int(sticker.id)
        self._sticker_alpha = 1.0
        self._sticker_uv = np.full(2, np.nan)
        # Views into MuJoCo's own arrays (bypassing dm_control's per-access wrappers: this is the
        # environment's hot path). They stay valid as long as `data` lives.
        raw = self.data.ptr
        self._raw_model, self._raw_data = model, raw
        self._timestep = float(model.opt.timestep)
        self._qpos = raw.qpos
        self._qpos_addresses = self.controlled_joints.qpos_addresses
        self._hand_xpos = raw.geom_xpos[int(hand.id)]
        grid_id = int(model.site(GRID_SITE).id)
        self._grid_xpos = raw.site_xpos[grid_id]
        self._grid_xmat = raw.site_xmat[grid_id].reshape(3, 3)
        # Grid coordinates are measured from the grid's corner, the site frame from its centre.
        self._grid_corner = np.array([0.5 * s for s in self.tactile_grid.size] + [0.0])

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

    # -- the grid's frame -------------------------------------------------------------------

    def to_grid(self, world_position: np.ndarray) -> np.ndarray:
        """World position -> grid coordinates ``(u, v, w)`` in metres (see ``tactile``)."""
        return (world_position - self._grid_xpos) @ self._grid_xmat + self._grid_corner

    def from_grid(self, grid_position: np.ndarray) -> np.ndarray:
        """Grid coordinates ``(u, v, w)`` -> world position in metres."""
        local = np.asarray(grid_position, dtype=float) - self._grid_corner
        return self._grid_xpos + self._grid_xmat @ local

    def hand_position(self) -> np.ndarray:
        """Hand centre in grid coordinates ``(u, v, w)``: ``w`` is its height above the skin."""
        return self.to_grid(self._hand_xpos)

    def hand_world_position(self) -> np.ndarray:
        """Hand centre in world coordinates (metres), a copy."""
        return self._hand_xpos.copy()

    # -- the sticker (its attached/detached state belongs to the task) ----------------------

    def sticker_position(self) -> np.ndarray:
        """Sticker centre ``(u, v)`` on the skin, in grid coordinates, where it was last placed
        (its height is 0; the site's small lift off the surface keeps it visible in renders)."""
        return self._sticker_uv.copy()

    def place_sticker(self, u: float, v: float, visible: bool = True) -> None:
        """Moves the sticker site to ``(u, v)`` on the skin and shows or hides it."""
        world = self.from_grid(np.array([u, v, 0.0]))
        body = self.model.site_bodyid[self._sticker_id]
        body_pos = self.data.xpos[body]
        body_rot = self.data.xmat[body].reshape(3, 3)
        local = (world - body_pos) @ body_rot
        local[2] = self.model.site_pos[self._sticker_id, 2]  # keep the site's lift off the skin
        self.model.site_pos[self._sticker_id] = local
        self._sticker_uv = np.array([u, v], dtype=float)
        self.show_sticker(visible)
        mujoco.mj_kinematics(self.model.ptr, self.data.ptr)

    def show_sticker(self, visible: bool) -> None:
        """Shows or hides the sticker in renders (it never collides)."""
        self.model.site_rgba[self._sticker_id, 3] = self._sticker_alpha if visible else 0.0

    # -- touch ------------------------------------------------------------------------------

    def tactile(self, sticker_on: bool) -> np.ndarray:
        """The tactile frame for the current pose, float32 ``tactile_grid.shape`` in [0, 1]."""
        sticker = self._sticker_uv if sticker_on else None
        return self.tactile_grid.read(
            self.hand_position(), self.hand_radius, sticker, self.sticker_radius
        )
