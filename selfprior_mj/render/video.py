r"""Episode videos: MP4 (H.264 through imageio-ffmpeg) or GIF, written atomically; a trained
agent's reaching video can carry a live trace of its expected free energy (Fig. 8b)."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Self

import dm_env
import imageio.v2 as imageio
import numpy as np
from dm_control.rl import control
from tqdm.auto import tqdm

from selfprior_mj.render.frames import FrameRenderer, TracePanel

__all__ = ["VideoWriter", "record_episode"]

Policy = Callable[[dm_env.TimeStep], np.ndarray]


class VideoWriter:
    """Writes RGB frames to ``path`` (``.mp4`` or ``.gif``); the file appears only when closed.

    Arguments:
        path: Output file; its suffix chooses the format.
        fps: Frames per second.
    """

    def __init__(self, path: str | os.PathLike, fps: float = 50.0) -> None:
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in (".mp4", ".gif"):
            raise ValueError(f"video path must end in .mp4 or .gif, got {self.path.name!r}")
        if fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._partial = self.path.with_name(f".{self.path.stem}.partial{suffix}")
        if suffix == ".mp4":
            self._writer = imageio.get_writer(
                self._partial,
                format="FFMPEG",
                fps=fps,
                codec="libx264",
                quality=7,
                pixelformat="yuv420p",
                macro_block_size=16,
                ffmpeg_log_level="error",
            )
        else:
            self._writer = imageio.get_writer(
                self._partial, format="GIF", mode="I", duration=1000.0 / fps, loop=0
            )
        self.frames = 0

    def append(self, frame: np.ndarray) -> None:
        """Adds one ``(height, width, 3)`` uint8 frame."""
        self._writer.append_data(frame)
        self.frames += 1

    def close(self, keep: bool = True) -> None:
        """Finishes the file (renaming it into place), or deletes it when ``keep`` is False."""
        self._writer.close()
        if keep and self.frames:
            os.replace(self._partial, self.path)
        else:
            self._partial.unlink(missing_ok=True)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        self.close(keep=exc_type is None)


def record_episode(
    env: control.Environment,
    policy: Policy,
    path: str | os.PathLike,
    camera: str = "top",
    size: int = 320,
    max_steps: int | None = None,
    progress: bool = True,
    trace: Callable[[], float] | None = None,
    trace_label: str = "EFE (nats)",
    trace_height: int = 112,
) -> dict:
    """Runs one episode from ``reset`` with ``policy`` and writes its video.

    With ``trace``, a function read right after each action (e.g. the agent's expected free
    energy, ``lambda: agent.expected_free_energy["total"]``), every frame gets a
    :class:`~selfprior_mj.render.frames.TracePanel` of ``trace_height`` pixels under the camera
    view and tactile panel: the live trace of the paper's Fig. 8b, with the sticker's attachment
    and removal marked. The frame at step ``t`` shows observation ``t`` and the value after the
    policy acted on it (the last frame, which no action follows, has none).

    Returns a summary from the task's evaluation-only state: steps, when the sticker was on,
    when it came off, the fraction of steps with the hand over the grid, the frame shape and,
    with ``trace``, its values.
    """
    fps = 1.0 / env.control_timestep()
    task = env.task
    time_step = env.reset()
    total = task.episode_length if max_steps is None else min(max_steps, task.episode_length)
    attached_at = 0 if task.sticker_attached else None
    removed_at = None
    on_grid = 0
    values: list[float] = []
    with (
        FrameRenderer(env.physics, camera=camera, size=size) as frames,
        VideoWriter(path, fps=fps) as video,
    ):
        panel = TracePanel(frames.width, trace_height, total, trace_label)
        for t in tqdm(range(total + 1), desc=f"rendering {Path(path).name}", disable=not progress):
            info = task.info(env.physics)
            on_grid += info["hand_on_grid"]
            final = t == total or time_step.last()
            action = None if final else policy(time_step)
            caption = f"t = {t:4d}   sticker {'on ' if info['sticker_attached'] else 'off'}"
            heights = [hand["position"][2] for hand in info["hands"].values()]
            caption += f"   hand height {' '.join(f'{1e3 * h:4.1f}' for h in heights)} mm"
            frame = frames.render(
                env.physics, time_step.observation, task.sticker_attached, caption
            )
            if trace is not None:
                values.append(math.nan if final else float(trace()))
                strip = panel.draw(np.asarray(values), attached_at, removed_at)
                frame = np.concatenate([frame, np.asarray(strip)], axis=0)
            video.append(frame)
            if final:
                break
            was_on = task.sticker_attached
            time_step = env.step(action)
            if task.sticker_attached and attached_at is None:
                attached_at = t + 1
            if was_on and not task.sticker_attached:
                removed_at = t + 1
    summary = {
        "path": str(path),
        "frames": video.frames,
        "fps": fps,
        "frame_shape": tuple(frame.shape),
        "sticker_attached_at": attached_at,
        "sticker_removed_at": removed_at,
        "hand_on_grid_fraction": on_grid / video.frames,
    }
    if trace is not None:
        summary["trace"] = values
    return summary
