"""``selfprior-mj evaluate RUN_DIR [RUN_DIR ...]``: the reaching protocol of Fig. 8 (§4.2) on
trained runs, with its controls."""

from __future__ import annotations

import argparse

from selfprior_mj.cli.common import (
    add_protocol_arguments,
    add_threads,
    protocol_config,
    protocol_line,
)

__all__ = ["add_evaluate_arguments", "evaluate"]


def evaluate(args: argparse.Namespace) -> int:
    """Runs the Fig. 8 protocol on trained runs and writes its outputs."""
    import torch

    from selfprior_mj.evaluation import evaluate_runs, write_outputs
    from selfprior_mj.run_dir import RunDir

    runs = [RunDir(run).check_trained().root for run in args.runs]  # fail before anything runs
    torch.set_num_threads(args.threads)
    config = protocol_config(args, args.seeds, "--seeds", record_tactile=True)
    result = evaluate_runs(runs, config, progress=not args.quiet)
    paths = write_outputs(result, args.out)
    print(
        f"{len(result.runs)} run(s) x {args.seeds} seeds; sticker on at step "
        f"{config.attach_step}, touch and removal counted within {config.reach_window} steps; "
        f"{100 * config.confidence:g}% intervals (Wilson for rates, bootstrap for means):"
    )
    for policy, summary in result.summary().items():
        print(protocol_line(policy, summary))
    print(f"wrote {', '.join(str(p) for p in paths.values())}")
    return 0


def add_evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the Fig. 8 evaluation protocol."""
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="trained run directories")
    parser.add_argument("--seeds", type=int, default=16, help="evaluation seeds per run")
    parser.add_argument("--out", required=True, help="output folder (created if needed)")
    add_protocol_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_threads(parser)
