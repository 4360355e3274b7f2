"""Rendering speed of video frames (camera view + tactile panel) under software or hardware GL.

The bodies' scene casts no shadows (``shadowsize="0"``, ``castshadow="false"``: in a top view
they carry no information, and under software GL they cost ~10x), so the setting left to choose
is offscreen multisampling. Measures, in one run, frames per second of the camera alone and of
the full composed frame (tactile panel, markers, caption) with 4x multisampling (the default) and
without; each the median of ``--repeats`` blocks of ``--frames`` frames of a babbling episode.

    python benchmarks/render_speed.py [--size 320] [--frames 100] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from selfprior_mj import tasks  # imports mujoco after choosing MUJOCO_GL
from selfprior_mj.babbling import UniformBabbling
from selfprior_mj.render.frames import FrameRenderer


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=320)
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    env = tasks.load("sticker_reach", seed=0, attach_step=0, episode_length=10**9)
    policy = UniformBabbling(env.action_spec(), seed=0)
    time_step = env.reset()
    poses = []
    for _ in range(args.frames):
        time_step = env.step(policy(time_step))
        poses.append((env.physics.joint_positions(), time_step.observation["tactile"]))

    def fps(frames: FrameRenderer, compose: bool) -> float:
        rates = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            for joints, tactile in poses:
                env.physics.set_joint_positions(joints)
                if compose:
                    frames.render(env.physics, tactile, True, "caption")
                else:
                    frames._renderer.update_scene(env.physics.data.ptr, camera="top")
                    frames._renderer.render()
            rates.append(len(poses) / (time.perf_counter() - start))
        return statistics.median(rates)

    print(
        f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}, {args.size}x{args.size} camera, median of "
        f"{args.repeats} x {args.frames} frames"
    )
    for label, samples in [("4x multisampling (default)", 4), ("no multisampling", 0)]:
        with FrameRenderer(env.physics, size=args.size, multisamples=samples) as frames:
            camera_fps, frame_fps = fps(frames, compose=False), fps(frames, compose=True)
        print(f"  {label:<28} camera {camera_fps:6.1f} fps, full frame {frame_fps:6.1f} fps")
    return 0


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    raise SystemExit(main())
