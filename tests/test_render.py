"""Offscreen rendering, the Fig. 8a-style frame and videos."""

from __future__ import annotations

import os
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from selfprior_mj import tasks
from selfprior_mj.babbling import UniformBabbling
from selfprior_mj.render import backend
from selfprior_mj.render.frames import FrameRenderer, TactilePanel
from selfprior_mj.render.video import VideoWriter, record_episode

RED, BLUE = np.array([230, 40, 30]), np.array([40, 110, 255])


def _has(image: np.ndarray, colour: np.ndarray) -> bool:
    return bool((np.abs(image.astype(int) - colour).sum(-1) < 30).any())


def test_the_panel_draws_touch_with_hand_and_sticker_markers() -> None:
    panel = TactilePanel((0.08, 0.03), margin=0.015, pixels_per_mm=3.0)
    tactile = np.zeros((80, 30), np.float32)
    tactile[10:20, 5:10] = 1.0
    image = np.asarray(
        panel.draw(tactile, np.array([0.06, 0.02, 0.0]), 0.006, (0.015, 0.007), 0.004)
    )
    assert image.shape == (180, 330, 3) == (panel.size[1], panel.size[0], 3)
    assert _has(image, RED) and _has(image, BLUE)
    # Taxel (u=15 mm, v=7 mm) is white, drawn at x = (15 + 15) * 3, y = 180 - (7 + 15) * 3.
    np.testing.assert_array_equal(image[180 - 22 * 3 - 1, 30 * 3 + 1], [255, 255, 255])
    assert (image[5, 5] == 110).all()  # the surround off the grid is mid-grey


@pytest.mark.parametrize("camera", ["top", "oblique"])
def test_a_frame_shows_the_body_beside_the_tactile_panel(camera: str) -> None:
    env = tasks.load("sticker_reach", seed=0, attach_step=0)
    time_step = env.reset()
    with FrameRenderer(env.physics, camera=camera, size=160) as frames:
        image = frames.render(env.physics, time_step.observation, True, "caption")
    assert image.dtype == np.uint8 and image.shape[0] % 16 == 0 and image.shape[1] % 16 == 0
    view = image[:, :160]
    assert view.std() > 10  # a scene, not a blank image
    assert _has(image[:, 160:], RED) and _has(image[:, 160:], BLUE)


def test_a_body_with_several_patches_gets_a_panel_per_patch() -> None:
    """The whole infant's frame stacks a panel for each of its patches; the sticker shows in
    the panel of the patch it is on, and its own patch's panel only."""
    env = tasks.load("sticker_reach_infant", seed=0)
    env.reset()
    physics = env.physics
    with FrameRenderer(physics, size=160) as frames:
        assert list(frames.panels) == [patch.name for patch in physics.patches]
        column = sum(panel.size[1] for panel in frames.panels.values())
        assert frames.height >= column
        for patch in ("tactile_torso", "tactile_right_forearm"):
            grid = physics.patch(patch).grid
            env.task.attach_sticker(physics, (0.5 * grid.size[0], 0.5 * grid.size[1]), patch)
            image = frames.render(physics, env.task.get_observation(physics), True, "caption")
            assert image.shape[0] % 16 == 0 and image.shape[1] % 16 == 0
            panels = image[:, 160:]
            rows = np.flatnonzero((np.abs(panels.astype(int) - BLUE).sum(-1) < 30).any(axis=1))
            # one patch's panel holds every blue pixel: they span less than its height
            assert rows.size and rows.max() - rows.min() < frames.panels[patch].size[1]


def test_unknown_camera_lists_the_cameras() -> None:
    env = tasks.load("sticker_reach")
    with pytest.raises(ValueError, match="top"):
        FrameRenderer(env.physics, camera="nope")


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_record_episode_writes_a_video_of_every_step(tmp_path, suffix: str) -> None:
    env = tasks.load("sticker_reach", seed=1, attach_step=5, episode_length=30)
    path = tmp_path / f"episode{suffix}"
    summary = record_episode(
        env, UniformBabbling(env.action_spec(), 1), path, size=96, progress=False
    )
    assert summary["frames"] == 31 and summary["sticker_attached_at"] == 5
    frames = iio.imread(path, index=None)
    assert len(frames) == 31
    assert not list(tmp_path.glob(".*partial*"))


def test_a_failed_recording_leaves_no_file(tmp_path) -> None:
    path = tmp_path / "broken.mp4"
    with pytest.raises(RuntimeError), VideoWriter(path) as video:
        video.append(np.zeros((32, 32, 3), np.uint8))
        raise RuntimeError("interrupted")
    assert not path.exists() and not list(tmp_path.iterdir())


def test_bad_video_paths_are_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match=".mp4 or .gif"):
        VideoWriter(tmp_path / "x.avi")


def test_configure_respects_a_user_choice(monkeypatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert backend.configure() == "osmesa"


def test_configure_picks_a_headless_backend_in_a_fresh_process() -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    done = subprocess.run(
        [sys.executable, "-c", "import selfprior_mj, os; print(os.environ.get('MUJOCO_GL'))"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert done.stdout.strip() in backend.BACKENDS


def test_a_backend_that_cannot_render_fails_with_the_packages_to_install() -> None:
    """With a windowing backend and no display, rendering fails with a message naming the
    Debian packages and the doctor command (run in a subprocess: the choice is per process)."""
    script = (
        "import selfprior_mj\n"
        "from selfprior_mj import tasks\n"
        "from selfprior_mj.render.frames import FrameRenderer\n"
        "try:\n"
        "    FrameRenderer(tasks.load('sticker_reach').physics)\n"
        "except Exception as err:\n"
        "    print(type(err).__name__, err)\n"
    )
    env = {**os.environ, "MUJOCO_GL": "glfw"}
    env.pop("DISPLAY", None)
    done = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=False
    )
    assert done.stdout.startswith("RenderingUnavailable"), done.stdout + done.stderr
    assert "libegl1" in done.stdout and "libosmesa6" in done.stdout and "doctor" in done.stdout


def test_probe_reports_a_backend_that_does_not_exist() -> None:
    result = backend.probe("not-a-backend", timeout=60)
    assert not result.works and result.detail
