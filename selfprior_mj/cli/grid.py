"""``selfprior-mj grid``: a seed grid (Fig. 8b: model seeds x env seeds), trained and evaluated
locally or on Ray, pooled into one report (:mod:`selfprior_mj.sweep`)."""

from __future__ import annotations

import argparse
import sys

from selfprior_mj.cli.common import add_protocol_arguments, protocol_config, protocol_line, say

__all__ = ["add_grid_arguments", "grid"]


def grid(args: argparse.Namespace) -> int:
    """Runs a seed grid; exit code 1 when a trial of this call failed or was killed."""
    from selfprior_mj.sweep import BackendUnavailable, GridBusy, GridSpec, make_backend
    from selfprior_mj.sweep.grid import parse_seeds, run_grid

    protocol = protocol_config(args, args.env_seeds, "--env-seeds")
    spec = GridSpec(
        args.out or f"runs/grid-{args.preset}",
        preset=args.preset,
        overrides=tuple(args.set),
        model_seeds=parse_seeds(args.model_seeds),
        protocol=protocol,
    )
    only = parse_seeds(args.only) if args.only else None
    try:
        backend = make_backend(
            args.backend, args.workers, args.address, args.cpus_per_trial, args.gpus_per_trial
        )
        result = run_grid(
            spec,
            backend,
            only=only,
            log=None if args.quiet else say,
            heartbeat_s=None if args.quiet else args.heartbeat,
        )
    except (BackendUnavailable, GridBusy) as err:
        print(f"selfprior-mj grid: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"\ninterrupted; run the same command again to resume (its state: "
            f"{spec.out / 'grid.json'})",
            file=sys.stderr,
        )
        return 130
    if result.protocol is not None:
        c = result.protocol.config
        print(
            f"pooled {len(result.protocol.runs)} run(s) x {len(c.seeds)} env seeds; sticker on "
            f"at step {c.attach_step}, touch and removal counted within {c.reach_window} steps; "
            f"{100 * c.confidence:g}% intervals (Wilson for rates, bootstrap for means):"
        )
        for policy, summary in result.protocol.summary().items():
            print(protocol_line(policy, summary))
    print(f"wrote {', '.join(str(p) for p in result.paths.values())}")
    ran = set(spec.model_seeds if only is None else only)
    bad = [t for t in result.trials if t.seed in ran and t.status in ("failed", "killed")]
    waiting = [t.seed for t in result.trials if t.status != "ok" and t not in bad]
    for trial in bad:
        print(
            f"seed {trial.seed} {trial.status}: {trial.error}; rerun it alone with "
            f"--only {trial.seed}",
            file=sys.stderr,
        )
    if waiting:
        print(f"not finished (outside --only): seeds {', '.join(map(str, waiting))}")
    return 1 if bad else 0


def add_grid_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of a seed grid (training, evaluation and where the trials run)."""
    from selfprior_mj.config import PRESETS

    parser.add_argument("--preset", default="cpu", choices=sorted(PRESETS))
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="override a training config value (repeatable), as for train.py",
    )
    parser.add_argument(
        "--model-seeds",
        default="0-7",
        metavar="SEEDS",
        help="training seeds, one trial each: 0-7 (default, the paper's 8), 3, or 0,2,5-6",
    )
    parser.add_argument(
        "--env-seeds",
        type=int,
        default=8,
        metavar="N",
        help="evaluation seeds 0..N-1 per trained run (default 8, the paper's)",
    )
    parser.add_argument("--out", help="the grid's folder (default: runs/grid-<preset>)")
    parser.add_argument(
        "--only",
        metavar="SEEDS",
        help="run just these model seeds (e.g. a failed one); the report pools every "
        "finished trial",
    )
    parser.add_argument(
        "--backend",
        default="local",
        choices=("local", "ray"),
        help="local: processes on this machine (default); ray: Ray tasks (pip install "
        '"selfprior-mj[ray]")',
    )
    parser.add_argument(
        "--workers",
        type=int,
        help="trials at once on this machine (default: one per core); with --backend ray, "
        "the CPUs of the local Ray instance",
    )
    parser.add_argument(
        "--address", help="with --backend ray: a running Ray cluster (auto, or host:port)"
    )
    parser.add_argument(
        "--cpus-per-trial",
        type=float,
        default=1.0,
        help="with --backend ray: CPUs (and torch threads) per trial (default 1)",
    )
    parser.add_argument(
        "--gpus-per-trial",
        type=float,
        default=0.0,
        help="with --backend ray: GPUs per trial (with --set training.device=cuda)",
    )
    add_protocol_arguments(parser)
    parser.add_argument(
        "--heartbeat",
        type=float,
        default=300.0,
        metavar="SECONDS",
        help="report each running trial's episodes this often (default 300)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress output")
