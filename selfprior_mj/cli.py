r"""The ``selfprior-mj`` command (also ``python -m selfprior_mj``).

- ``selfprior-mj doctor``: versions, the chosen ``MUJOCO_GL``, and which offscreen backends render.
- ``selfprior-mj video``: a random-policy (babbling) episode with a sticker, as an MP4 or GIF.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import platform
import sys
from collections.abc import Sequence

from selfprior_mj.render import backend

__all__ = ["main"]

_PACKAGES = ("selfprior-mj", "mujoco", "dm-control", "numpy", "torch", "zuko", "imageio")


def _version(package: str) -> str:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def doctor(args: argparse.Namespace) -> int:
    """Prints what rendering and the stack need; exit code 1 when no backend renders."""
    print(f"python {platform.python_version()} on {platform.platform()}")
    for package in _PACKAGES:
        print(f"  {package:<13} {_version(package)}")
    try:
        import imageio_ffmpeg

        print(f"  ffmpeg        {imageio_ffmpeg.get_ffmpeg_exe()}")
    except Exception as err:  # noqa: BLE001 - report, do not fail the report
        print(f"  ffmpeg        unavailable ({err}): MP4 videos will fail, GIF still works")
    print(f"MUJOCO_GL = {os.environ.get('MUJOCO_GL', '<unset>')} (chosen for this process)")
    working = []
    for name in backend.BACKENDS:
        result = backend.probe(name)
        status = "works" if result.works else f"fails: {result.detail}"
        print(f"  {name:<7} {status}")
        if result.works:
            working.append(name)
        else:
            print(f"          packages: {' '.join(backend.DEBIAN_PACKAGES[name])}")
    if not working:
        print(backend.install_hint())
        return 1
    print(f"offscreen rendering works with: {', '.join(working)}")
    return 0


def video(args: argparse.Namespace) -> int:
    """Renders one babbling episode with a sticker."""
    from selfprior_mj import tasks
    from selfprior_mj.babbling import UniformBabbling
    from selfprior_mj.render.video import record_episode

    options = {"attach_step": args.attach_step, "episode_length": args.steps}
    env = tasks.load(args.task, seed=args.seed, **options)
    policy = UniformBabbling(env.action_spec(), seed=args.seed)
    summary = record_episode(env, policy, args.out, camera=args.camera, size=args.size)
    print(
        f"wrote {summary['path']}: {summary['frames']} frames at {summary['fps']:.0f} fps; "
        f"sticker on at t={summary['sticker_attached_at']}, "
        f"removed at t={summary['sticker_removed_at']}; "
        f"hand over the grid {100 * summary['hand_on_grid_fraction']:.0f}% of steps"
    )
    return 0


def add_video_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of a babbling-episode video."""
    parser.add_argument("--task", default="sticker_reach", help="registered task name")
    parser.add_argument("--seed", type=int, default=0, help="seed of the task and the policy")
    parser.add_argument(
        "--attach-step", type=int, default=100, help="step at which the sticker is attached"
    )
    parser.add_argument("--steps", type=int, default=1000, help="episode length in steps")
    parser.add_argument("--camera", default="top", help="MJCF camera: top or oblique")
    parser.add_argument("--size", type=int, default=320, help="camera image side in pixels")
    parser.add_argument(
        "--out", default="videos/random_policy.mp4", help="output file (.mp4 or .gif)"
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="selfprior-mj", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("doctor", help="report versions and working render backends").set_defaults(
        run=doctor
    )
    video_parser = commands.add_parser("video", help="render a babbling episode with a sticker")
    add_video_arguments(video_parser)
    video_parser.set_defaults(run=video)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``selfprior-mj`` command."""
    args = _parser().parse_args(argv)
    try:
        return args.run(args)
    except (backend.RenderingUnavailable, ValueError, KeyError, TypeError) as err:
        print(f"selfprior-mj {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
