"""``selfprior-mj actor-offline RUN_DIR``: a probe: the actor-critic trained alone on a run's frozen
models (:mod:`selfprior_mj.probes.offline`)."""

from __future__ import annotations

import argparse

from selfprior_mj.cli.common import add_threads

__all__ = ["actor_offline", "add_actor_offline_arguments"]


def actor_offline(args: argparse.Namespace) -> int:
    """Trains a (fresh) actor and utility on a run's frozen models and reports reaching."""
    import torch
    from tqdm.auto import tqdm

    from selfprior_mj.probes.offline import train_actor_offline

    def report(r: dict) -> None:
        tqdm.write(
            f"  after {r['updates']:>6} updates: reach {100 * r['reach_rate']:5.1f}%  removal "
            f"{100 * r['removal_rate']:5.1f}%  hand over the grid {100 * r['on_grid']:4.1f}%"
        )

    torch.set_num_threads(args.threads)
    train_actor_offline(
        args.run,
        args.updates,
        fresh=not args.keep_actor,
        overrides=args.set,
        eval_every=args.eval_every,
        seeds=range(args.seeds),
        deterministic=not args.stochastic,
        progress=not args.quiet,
        report=report,
    )
    return 0


def add_actor_offline_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run", metavar="RUN_DIR", help="a trained run directory")
    parser.add_argument("--updates", type=int, default=1000, help="actor-critic updates")
    parser.add_argument("--eval-every", type=int, default=0, help="evaluate every N updates")
    parser.add_argument("--seeds", type=int, default=8, help="evaluation seeds")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="actor_critic.* or efe.action_entropy override (repeatable)",
    )
    parser.add_argument(
        "--keep-actor", action="store_true", help="continue the run's actor and utility"
    )
    parser.add_argument(
        "--stochastic", action="store_true", help="evaluate sampled actions (default: mean)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_threads(parser)
