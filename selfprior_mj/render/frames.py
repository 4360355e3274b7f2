r"""Video frames: a camera view of the body beside the tactile panel, as in Fig. 8a.

The tactile panel draws the 80 x 30 taxel image in grey (black = no touch, white = full touch) on
a mid-grey surround that covers the hand's whole workspace (the grid plus the workspace margin),
with the hand as a red circle and an attached sticker as a blue circle, both at their true radii.
The grid's ``u`` axis runs to the right and ``v`` upwards, which matches the ``top`` camera
(image right = world +x = along the forearm, image up = world +y = away from the torso).

A body with several skin patches gets one panel per patch, stacked in the body's patch order
and each named, with the hands that can press it (those within its surround) and the sticker
when it is on that patch.

:class:`TracePanel` adds a strip under the frame with a live trace of one scalar over the
episode, the agent's expected free energy in a reaching video (the paper's Fig. 8b, as it
unfolds): the curve so far, a cursor at the current step, and the sticker's attachment and
removal as vertical lines. It is drawn with PIL in well under a millisecond.

Render settings are chosen for software GL on a CPU machine: shadows off (they carry no
information in these views) and offscreen multisampling at 4 samples by default; see
``benchmarks/render_speed.py`` for what each costs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Self

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from selfprior_mj.body import InfantPhysics
from selfprior_mj.render import backend

__all__ = ["FrameRenderer", "TactilePanel", "TracePanel"]

_BACKGROUND = (24, 24, 28)
_SURROUND = (110, 110, 110)
_HAND = (230, 40, 30)
_STICKER = (40, 110, 255)
_TEXT = (235, 235, 235)
_TRACE = (255, 170, 40)
_AXES = (90, 90, 96)
_REMOVED = (60, 200, 90)


def _even16(n: int) -> int:
    """Rounds up to a multiple of 16 (H.264 macro blocks: no resizing, no warning)."""
    return -(-n // 16) * 16


@dataclass(frozen=True)
class TactilePanel:
    """Draws one tactile frame with hand and sticker markers.

    Arguments:
        grid_size: Sensor surface ``(along, across)`` in metres.
        margin: Surround drawn on every side of the grid (m): the workspace margin.
        pixels_per_mm: Scale of the panel.
    """

    grid_size: tuple[float, float]
    margin: float = 0.015
    pixels_per_mm: float = 3.0

    @property
    def size(self) -> tuple[int, int]:
        """Panel ``(width, height)`` in pixels."""
        scale = 1e3 * self.pixels_per_mm
        return (
            round((self.grid_size[0] + 2 * self.margin) * scale),
            round((self.grid_size[1] + 2 * self.margin) * scale),
        )

    def _to_pixels(self, u: float, v: float) -> tuple[float, float]:
        scale = 1e3 * self.pixels_per_mm
        height = self.size[1]
        return (u + self.margin) * scale, height - (v + self.margin) * scale

    def draw(
        self,
        tactile: np.ndarray,
        hand: np.ndarray,
        hand_radius: float,
        sticker: np.ndarray | None,
        sticker_radius: float,
    ) -> Image.Image:
        """The panel as an RGB image. ``hand`` is ``(u, v, w)`` or ``(n, 3)`` for ``n`` hands,
        ``sticker`` ``(u, v)`` or None."""
        width, height = self.size
        panel = Image.new("RGB", (width, height), _SURROUND)
        # Taxel image: rows are u (along), columns v (across); show u right and v up.
        grey = (np.clip(tactile, 0.0, 1.0) * 255).astype(np.uint8).T[::-1]
        x0, y1 = self._to_pixels(0.0, 0.0)
        x1, y0 = self._to_pixels(*self.grid_size)
        image = Image.fromarray(grey, mode="L").resize(
            (round(x1 - x0), round(y1 - y0)), Image.Resampling.NEAREST
        )
        panel.paste(image.convert("RGB"), (round(x0), round(y0)))
        draw = ImageDraw.Draw(panel)
        scale = 1e3 * self.pixels_per_mm
        if sticker is not None:
            self._circle(draw, sticker[0], sticker[1], sticker_radius * scale, _STICKER)
        for u, v, _ in np.reshape(hand, (-1, 3)).tolist():
            self._circle(draw, u, v, hand_radius * scale, _HAND)
        return panel

    def _circle(
        self, draw: ImageDraw.ImageDraw, u: float, v: float, r: float, colour: tuple
    ) -> None:
        x, y = self._to_pixels(u, v)
        draw.ellipse((x - r, y - r, x + r, y + r), outline=colour, width=2)


class FrameRenderer:
    """Renders episode frames: camera view | tactile panel, with a caption.

    Arguments:
        physics: The body to render (its model sets the scene).
        camera: MJCF camera name (``top`` or ``oblique`` in the shipped bodies).
        size: Camera image side in pixels.
        margin: Workspace margin (m) drawn around the grid in the tactile panel.
        multisamples: Offscreen anti-aliasing samples (0 turns it off: faster, jagged edges).

    Example:
        >>> from selfprior_mj import tasks
        >>> env = tasks.load("sticker_reach", seed=0, attach_step=0)
        >>> time_step = env.reset()
        >>> with FrameRenderer(env.physics) as frames:
        ...     image = frames.render(env.physics, time_step.observation, True, "t=0")
        >>> image.shape[2], image.dtype
        (3, dtype('uint8'))
    """

    def __init__(
        self,
        physics: InfantPhysics,
        camera: str = "top",
        size: int = 320,
        margin: float = 0.015,
        multisamples: int = 4,
    ) -> None:
        model = physics.model.ptr
        try:
            model.camera(camera)
        except KeyError:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise ValueError(f"no camera {camera!r} in the body; cameras: {names}") from None
        model.vis.quality.offsamples = int(multisamples)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, size)
        model.vis.global_.offheight = max(model.vis.global_.offheight, size)
        self.camera = camera
        self.size = int(size)
        self._renderer = backend.renderer(model, self.size, self.size)
        self._options = mujoco.MjvOption()
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        scale = 3.0 if len(physics.patches) == 1 else 2.0  # several panels share the column
        self.panels = {
            p.name: TactilePanel(p.grid.size, margin=margin, pixels_per_mm=scale)
            for p in physics.patches
        }
        self._label = 0 if len(self.panels) == 1 else 16  # a patch's name above its panel
        panel_w = max(panel.size[0] for panel in self.panels.values())
        panel_h = sum(panel.size[1] + self._label for panel in self.panels.values())
        panel_h += 8 * (len(self.panels) - 1)
        self._gap = 16
        self._column = (panel_w, panel_h)
        self.width = _even16(self.size + self._gap + panel_w + self._gap)
        self.height = _even16(max(self.size, panel_h + 40))
        self._font = ImageFont.load_default(size=14)

    @property
    def panel(self) -> TactilePanel:
        """The tactile panel of a body with one patch."""
        if len(self.panels) != 1:
            raise ValueError(f"the body has {len(self.panels)} patches: see .panels")
        return next(iter(self.panels.values()))

    def render(
        self,
        physics: InfantPhysics,
        tactile: np.ndarray | Mapping[str, np.ndarray],
        sticker_on: bool,
        caption: str = "",
    ) -> np.ndarray:
        """One RGB frame ``(height, width, 3)`` uint8 for the current pose. ``tactile`` is the
        frame of a body's only patch, or every patch's by name (an observation will do)."""
        if not isinstance(tactile, Mapping):
            tactile = {physics.patch().name: tactile}
        self._renderer.update_scene(
            physics.data.ptr, camera=self.camera, scene_option=self._options
        )
        view = self._renderer.render()
        frame = Image.new("RGB", (self.width, self.height), _BACKGROUND)
        frame.paste(Image.fromarray(view), (0, (self.height - self.size) // 2))
        draw = ImageDraw.Draw(frame)
        x = self.size + self._gap
        y = (self.height - self._column[1]) // 2
        for patch in physics.patches:
            panel = self.panels[patch.name]
            hands = [physics.hand_position(physics.hands[h], patch.name) for h in patch.hands]
            on_it = sticker_on and physics.sticker_patch == patch.name
            image = panel.draw(
                tactile[patch.name],
                np.reshape(hands, (-1, 3)),
                physics.hand_radius,
                physics.sticker_position() if on_it else None,
                physics.sticker_radius,
            )
            if self._label:
                draw.text((x, y), patch.name, fill=_TEXT, font=self._font)
            frame.paste(image, (x, y + self._label))
            y += self._label + image.size[1] + 8
        if caption:
            draw.text((x, y), caption, fill=_TEXT, font=self._font)
        return np.asarray(frame)

    def close(self) -> None:
        """Frees the GL context."""
        self._renderer.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class TracePanel:
    """A live trace of one value per step (EFE in a reaching video), drawn with PIL.

    The x axis spans the whole episode (``steps``) so the curve grows to the right; the y axis
    spans the finite values so far (with a little headroom), so it rescales as the trace
    unfolds. Vertical lines mark events (the sticker's attachment in blue, its removal in
    green).

    Arguments:
        width, height: Panel size in pixels (the height rounded up to a multiple of 16, so that
            frames stacked with it stay H.264-friendly).
        steps: Last step of the x axis (the episode's length).
        label: What the trace is, shown with its current value.

    Example:
        >>> panel = TracePanel(320, 96, steps=100)
        >>> panel.draw(np.array([3.0, 2.0, np.nan]), attached_at=1).size
        (320, 96)
    """

    def __init__(self, width: int, height: int, steps: int, label: str = "EFE (nats)") -> None:
        self.width, self.height = int(width), _even16(int(height))
        self.steps = max(1, int(steps))
        self.label = label
        self._font = ImageFont.load_default(size=12)
        self._box = (56, 18, self.width - 10, self.height - 8)  # left, top, right, bottom

    def draw(
        self,
        values: np.ndarray,
        attached_at: int | None = None,
        removed_at: int | None = None,
    ) -> Image.Image:
        """The panel for the trace ``values[0..t]`` (NaN where there is no value yet)."""
        panel = Image.new("RGB", (self.width, self.height), _BACKGROUND)
        draw = ImageDraw.Draw(panel)
        left, top, right, bottom = self._box
        draw.rectangle(self._box, outline=_AXES)
        values = np.asarray(values, dtype=float)
        t = len(values) - 1
        x = left + (right - left) * np.arange(len(values)) / self.steps
        for step, colour in ((attached_at, _STICKER), (removed_at, _REMOVED)):
            if step is not None and step <= t:
                xs = left + (right - left) * step / self.steps
                draw.line((xs, top, xs, bottom), fill=colour, width=1)
        draw.line((x[-1], top, x[-1], bottom), fill=_AXES, width=1)
        finite = np.isfinite(values)
        current = values[finite][-1] if finite.any() else math.nan
        text = f"{self.label}  {current:.2f}" if finite.any() else f"{self.label}  -"
        draw.text((left, 2), text, fill=_TEXT, font=self._font)
        if finite.any():
            low, high = float(values[finite].min()), float(values[finite].max())
            pad = max(0.05 * (high - low), 1e-3 * max(1.0, abs(high)))
            low, high = low - pad, high + pad
            y = bottom - (bottom - top) * (values - low) / (high - low)
            points = list(zip(x[finite].tolist(), y[finite].tolist(), strict=True))
            if len(points) > 1:
                draw.line(points, fill=_TRACE, width=2)
            else:
                draw.point(points, fill=_TRACE)
            draw.text((4, top - 2), f"{high:.4g}", fill=_TEXT, font=self._font)
            draw.text((4, bottom - 12), f"{low:.4g}", fill=_TEXT, font=self._font)
        return panel
