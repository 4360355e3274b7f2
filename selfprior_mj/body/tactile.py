r"""The tactile skin: the paper's proximity rule, rasterised on taxel grids, one per skin patch.

The paper (§4.2) lights the left forearm's sensor array "whenever the right hand is above the left
forearm at a height of <= 10 mm ... with intensity inversely proportional to the hand's height", and a
sticker reads as touch wherever it lies. Contact sensors light about one taxel per contact point
and know nothing of height, so the rule is computed here from geometry instead (see
``shared/notes/field-notes.md``).

A body's skin is one or more **patches** (:class:`Patch`), each a box site of the MJCF with its
own frame, size and taxel grid (:class:`TactileGrid`); the paper's body and the 5-joint arm have
one, the forearm's. Everything below holds per patch, in the patch's own frame, so a patch on a
moving link carries its taxels with it.

Conventions, fixed once here and used everywhere:

- **Grid coordinates** ``(u, v, w)`` in metres: ``u`` along the grid (the site's x axis), ``v``
  across it (the site's y axis), both measured from the grid's corner, so the surface spans
  ``[0, size_u] x [0, size_v]``; ``w`` is the height above the sensor plane.
- **Taxel** ``[i, j]`` covers ``u in [i, i + 1) * pitch_u`` and ``v in [j, j + 1) * pitch_v``; its
  centre is at ``(i + 1/2, j + 1/2) * pitch``. Array index 0 is the elbow end / the forearm edge.
- **A disk presses a taxel** when the taxel's centre lies in the disk (boundary included). A hand
  whose centre is just off the edge still presses the taxels its disk covers.
- **Height law (linear)**: a hand of height ``w`` presses with intensity
  ``1 - w / touch_range`` for ``0 <= w <= touch_range`` (1 at contact, 0.5 at 5 mm, 0 at 10 mm)
  and not at all above it; ``w < 0`` reads 1. "Inversely proportional" cannot be taken literally
  (``1 / w`` has no maximum), and a linear fall to zero at the range is the simplest law with the
  stated end points.
- **Sticker**: taxels under an attached sticker read 1; where hand and sticker overlap, the
  larger intensity wins.
- **Several hands**: each hand presses a patch by the same rule; where two overlap, the larger
  intensity wins, as with the sticker.

**Patches in the MJCF.** A patch is a box site ``S`` with a custom numeric ``S_shape`` (taxels
along, across); its x/y half-sizes span the surface and its z axis is the outward normal. The
touch range (numeric ``tactile_range``) is one for the whole skin. A patch's frame is the
observation's key: the paper's forearm patch is the site ``tactile``, observed as ``tactile``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

__all__ = ["Patch", "TactileGrid", "patches_from_model"]

SHAPE_SUFFIX = "_shape"
RANGE_NUMERIC = "tactile_range"


@dataclass(frozen=True)
class TactileGrid:
    """A planar taxel grid and the proximity rule that reads it.

    Arguments:
        shape: Taxels ``(along, across)``, e.g. ``(80, 30)``.
        size: Extent ``(along, across)`` of the sensor surface in metres, e.g. ``(0.08, 0.03)``.
        touch_range: Height in metres above which a hand presses nothing (0.01 in the paper).

    Example:
        >>> grid = TactileGrid(shape=(80, 30), size=(0.08, 0.03), touch_range=0.01)
        >>> frame = grid.read(hand=(0.04, 0.015, 0.0), hand_radius=0.006)
        >>> frame.shape, float(frame.max()), int((frame == 1).sum())
        ((80, 30), 1.0, 112)
    """

    shape: tuple[int, int]
    size: tuple[float, float]
    touch_range: float
    _centres_u: np.ndarray = field(init=False, repr=False, compare=False)
    _centres_v: np.ndarray = field(init=False, repr=False, compare=False)
    _pitch: tuple[float, float] = field(init=False, repr=False, compare=False)
    # the last sticker's place and its taxels (a sticker stays put on its patch for many frames)
    _sticker_disk: list = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n_u, n_v = (int(n) for n in self.shape)
        if n_u < 1 or n_v < 1 or (n_u, n_v) != tuple(self.shape):
            raise ValueError(f"tactile grid shape must be two positive integers, got {self.shape}")
        if not (self.size[0] > 0 and self.size[1] > 0):
            raise ValueError(f"tactile grid size must be positive (metres), got {self.size}")
        if not self.touch_range > 0:
            raise ValueError(f"touch_range must be positive (metres), got {self.touch_range}")
        object.__setattr__(self, "shape", (n_u, n_v))
        object.__setattr__(self, "size", (float(self.size[0]), float(self.size[1])))
        p_u, p_v = self.size[0] / n_u, self.size[1] / n_v
        object.__setattr__(self, "_pitch", (p_u, p_v))
        object.__setattr__(self, "_centres_u", (np.arange(n_u) + 0.5) * p_u)
        object.__setattr__(self, "_centres_v", (np.arange(n_v) + 0.5) * p_v)
        object.__setattr__(self, "_sticker_disk", [None, None])

    @classmethod
    def from_site(cls, model: mujoco.MjModel, site: str) -> TactileGrid:
        """Reads the grid of the patch ``site``: its box half-sizes give the surface, the custom
        numerics ``<site>_shape`` (2 values) and ``tactile_range`` (1 value) the taxels and the
        touch range."""
        try:
            box = model.site(site)
        except KeyError:
            raise ValueError(f"the body has no site {site!r} for a skin patch") from None
        try:
            shape = model.numeric(site + SHAPE_SUFFIX).data
            touch_range = model.numeric(RANGE_NUMERIC).data
        except KeyError as err:
            raise ValueError(
                f"skin patch {site!r} needs the custom numerics {site + SHAPE_SUFFIX!r} (taxels "
                f"along, across) and {RANGE_NUMERIC!r} (metres); missing: {err}"
            ) from None
        if len(shape) != 2 or len(touch_range) != 1:
            raise ValueError(
                f"{site + SHAPE_SUFFIX!r} needs 2 values and {RANGE_NUMERIC!r} 1, got "
                f"{len(shape)} and {len(touch_range)}"
            )
        if int(box.type[0]) != int(mujoco.mjtGeom.mjGEOM_BOX):
            raise ValueError(
                f"skin patch {site!r} must be a box site (its x/y half-sizes span it)"
            )
        half = box.size
        return cls(
            shape=(int(shape[0]), int(shape[1])),
            size=(2.0 * float(half[0]), 2.0 * float(half[1])),
            touch_range=float(touch_range[0]),
        )

    @property
    def area(self) -> float:
        """The surface's area in square metres."""
        return self.size[0] * self.size[1]

    @property
    def pitch(self) -> tuple[float, float]:
        """Taxel spacing ``(along, across)`` in metres."""
        return self._pitch

    @property
    def taxel_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Taxel centre coordinates ``(u of each row, v of each column)`` in metres."""
        return self._centres_u.copy(), self._centres_v.copy()

    def intensity(self, height: float) -> float:
        """The linear height law: ``clip(1 - height / touch_range, 0, 1)``."""
        return min(1.0, max(0.0, 1.0 - height / self.touch_range))

    def contains(self, u: float, v: float, margin: float = 0.0) -> bool:
        """Whether ``(u, v)`` lies on the surface shrunk by ``margin`` metres on every side."""
        return margin <= u <= self.size[0] - margin and margin <= v <= self.size[1] - margin

    def distance_to_surface(self, u: float, v: float) -> float:
        """In-plane distance (m) from ``(u, v)`` to the sensor surface; 0 on it."""
        du = max(-u, u - self.size[0], 0.0)
        dv = max(-v, v - self.size[1], 0.0)
        return math.hypot(du, dv)

    def _disk(self, u: float, v: float, radius: float) -> tuple[slice, slice, np.ndarray] | None:
        """The taxels whose centres lie in the disk ``(u, v, radius)``: the bounding box of
        candidate taxels and a mask over it (``None`` when the box is empty).

        Only the disk's bounding box is looked at, so the cost does not grow with the grid.
        """
        p_u, p_v = self._pitch
        # Bounding box of candidate taxels, one wider than needed so that rounding at the rim
        # never drops a taxel; the distance test below decides.
        i0 = max(0, math.floor((u - radius) / p_u - 0.5))
        i1 = min(self.shape[0], math.ceil((u + radius) / p_u - 0.5) + 1)
        j0 = max(0, math.floor((v - radius) / p_v - 0.5))
        j1 = min(self.shape[1], math.ceil((v + radius) / p_v - 0.5) + 1)
        if i0 >= i1 or j0 >= j1:
            return None
        du = self._centres_u[i0:i1] - u
        dv = self._centres_v[j0:j1] - v
        # A relative tolerance keeps taxels exactly on the rim inside despite rounding.
        inside = np.add.outer(du * du, dv * dv) <= radius * radius * (1.0 + 1e-9)
        return slice(i0, i1), slice(j0, j1), inside

    def press(self, out: np.ndarray, u: float, v: float, radius: float, intensity: float) -> None:
        """Raises the taxels whose centres lie in the disk ``(u, v, radius)`` to ``intensity``."""
        if intensity > 0.0 and self._meets(u, v, radius):
            self._draw(out, u, v, radius, intensity)

    def _meets(self, u: float, v: float, radius: float) -> bool:
        """Whether the disk ``(u, v, radius)`` can cover a taxel centre: a cheap test on its
        bounding box that spares most misses the cost of :meth:`_draw`."""
        return -radius <= u <= self.size[0] + radius and -radius <= v <= self.size[1] + radius

    def _draw(self, out: np.ndarray, u: float, v: float, radius: float, intensity: float) -> None:
        self._stamp(out, self._disk(u, v, radius), intensity)

    @staticmethod
    def _stamp(out: np.ndarray, disk: tuple | None, intensity: float) -> None:
        if disk is not None:
            rows, cols, inside = disk
            patch = out[rows, cols]
            np.maximum(patch, np.float32(intensity), out=patch, where=inside)

    def touches(self, hand: tuple[float, float, float] | np.ndarray, hand_radius: float) -> bool:
        """Whether a hand at ``(u, v, w)`` presses any taxel: what :meth:`read` would show of it,
        without drawing the frame."""
        u, v, w = np.asarray(hand, dtype=float).tolist()
        if self.intensity(w) <= 0.0:
            return False
        disk = self._disk(u, v, hand_radius)
        return disk is not None and bool(disk[2].any())

    def read(
        self,
        hand: tuple[float, float, float] | np.ndarray,
        hand_radius: float,
        sticker: tuple[float, float] | np.ndarray | None = None,
        sticker_radius: float = 0.0,
    ) -> np.ndarray:
        """One tactile frame, float32 of ``shape`` in [0, 1].

        Arguments:
            hand: Hand centre ``(u, v, w)`` in grid coordinates (metres), or the centres of
                several hands (an ``(n, 3)`` array or a list of ``(u, v, w)``; none when empty).
            hand_radius: Radius of a hand's disk (metres).
            sticker: Sticker centre ``(u, v)`` in grid coordinates, or ``None`` when none is on.
            sticker_radius: Radius of the sticker (metres).
        """
        frame = np.zeros(self.shape, dtype=np.float32)
        if isinstance(hand, np.ndarray):
            hands = [hand.tolist()] if hand.ndim == 1 else hand.tolist()
        elif len(hand) and isinstance(hand[0], (int, float, np.floating)):
            hands = [hand]
        else:
            hands = hand
        touch_range = self.touch_range
        for u, v, w in hands:
            # (w == touch_range presses with intensity 0: nothing)
            if w < touch_range and self._meets(u, v, hand_radius):
                self._draw(frame, u, v, hand_radius, self.intensity(w))
        if sticker is not None:
            su, sv = np.asarray(sticker, dtype=float).tolist()
            place, disk = self._sticker_disk
            if place != (su, sv, sticker_radius):
                place = (su, sv, sticker_radius)
                disk = self._disk(su, sv, sticker_radius) if self._meets(*place) else None
                self._sticker_disk[:] = place, disk
            self._stamp(frame, disk, 1.0)
        return frame


@dataclass(frozen=True)
class Patch:
    """One patch of skin: a box site of the MJCF and its taxel grid.

    Arguments:
        name: The site's name, which is also the key of the patch's tactile observation.
        grid: Its taxels and the touch rule (:class:`TactileGrid`).
        site_id: The site's index in the model.
        body_id: The body it rides on.
        hands: Indices (into the body's hands, in model order) of the hands that can press it:
            every hand but those on the patch's own limb (a hand never lights its own forearm).
    """

    name: str
    grid: TactileGrid
    site_id: int
    body_id: int
    hands: tuple[int, ...]


def _ancestors(model: mujoco.MjModel, body: int) -> list[int]:
    """``body`` and its ancestors up to the world body (excluded), nearest first."""
    chain = []
    while body > 0:
        chain.append(body)
        body = int(model.body_parentid[body])
    return chain


def patches_from_model(model: mujoco.MjModel, hand_bodies: list[int]) -> tuple[Patch, ...]:
    """Every skin patch the model defines (box sites with a numeric ``<site>_shape``), in site
    order, and which of the hands (on bodies ``hand_bodies``) can press each.

    A hand's **limb** is the chain of bodies from the hand up to the trunk, the nearest body
    that carries every hand (excluded); a hand cannot press a patch on its own limb. With one
    hand the trunk is the hand's own body, so the limb is empty and the hand presses every patch.
    """
    chains = [_ancestors(model, body) for body in hand_bodies]
    shared = set.intersection(*(set(chain) for chain in chains)) if chains else set()
    limbs = [
        set(chain[: next((i for i, b in enumerate(chain) if b in shared), len(chain))])
        for chain in chains
    ]
    patches = []
    for i in range(model.nsite):
        name = model.site(i).name
        try:
            model.numeric(name + SHAPE_SUFFIX)
        except KeyError:
            continue
        body = int(model.site_bodyid[i])
        hands = tuple(h for h, limb in enumerate(limbs) if body not in limb)
        patches.append(Patch(name, TactileGrid.from_site(model, name), i, body, hands))
    if not patches:
        raise ValueError(
            "the body defines no skin: it needs at least one box site S with a custom numeric "
            f"'S{SHAPE_SUFFIX}' (taxels along, across), and the numeric {RANGE_NUMERIC!r} "
            "(metres)"
        )
    return tuple(patches)
