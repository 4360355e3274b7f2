"""``selfprior-mj video``: a babbling episode with a sticker, or with ``--run`` a trained agent's
reaching episode with its expected free energy traced under the frame."""

from __future__ import annotations

import argparse
import math

from selfprior_mj.cli.common import add_threads

__all__ = ["add_video_arguments", "video"]


def video(args: argparse.Namespace) -> int:
    """Renders one babbling episode with a sticker, or with ``--run`` a trained agent's
    reaching episode (evaluation seed ``--seed``) with its EFE traced under the frame."""
    from selfprior_mj import tasks
    from selfprior_mj.babbling import UniformBabbling
    from selfprior_mj.render.video import record_episode

    options = {"attach_step": args.attach_step, "episode_length": args.steps}
    trace = None
    if args.run is None:
        env = tasks.load(args.task or "sticker_reach", seed=args.seed, **options)
        policy = UniformBabbling(env.action_spec(), seed=args.seed)
        out = args.out or "videos/random_policy.mp4"
    else:
        import torch

        from selfprior_mj.policy import Agent
        from selfprior_mj.run_dir import RunDir
        from selfprior_mj.seeds import evaluation_env_seed
        from selfprior_mj.training.loop import load_checkpoint

        torch.set_num_threads(args.threads)
        run = RunDir(args.run).check_trained().root
        config, model, _ = load_checkpoint(run)
        env = tasks.load(
            args.task or config.training.task, seed=evaluation_env_seed(args.seed), **options
        )
        agent = Agent(model)
        policy = agent.act
        out = args.out or f"videos/reaching_{run.resolve().name}.mp4"

        def trace() -> float:
            return agent.expected_free_energy.get("total", math.nan)

    summary = record_episode(env, policy, out, camera=args.camera, size=args.size, trace=trace)
    print(
        f"wrote {summary['path']}: {summary['frames']} frames at {summary['fps']:.0f} fps; "
        f"sticker on at t={summary['sticker_attached_at']}, "
        f"removed at t={summary['sticker_removed_at']}; "
        f"hand over the grid {100 * summary['hand_on_grid_fraction']:.0f}% of steps"
    )
    return 0


def add_video_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of an episode video (babbling, or a trained agent with ``--run``)."""
    parser.add_argument(
        "--run",
        metavar="RUN_DIR",
        help="a trained run: render its agent (with an EFE trace) instead of babbling",
    )
    parser.add_argument(
        "--task", help="registered task name (default: sticker_reach, or the run's task)"
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the task and the policy; with --run the evaluation seed",
    )
    parser.add_argument(
        "--attach-step", type=int, default=100, help="step at which the sticker is attached"
    )
    parser.add_argument("--steps", type=int, default=1000, help="episode length in steps")
    parser.add_argument("--camera", default="top", help="MJCF camera: top or oblique")
    parser.add_argument("--size", type=int, default=320, help="camera image side in pixels")
    parser.add_argument(
        "--out",
        help="output file (.mp4 or .gif); default videos/random_policy.mp4, or "
        "videos/reaching_<run>.mp4 with --run",
    )
    add_threads(parser)
