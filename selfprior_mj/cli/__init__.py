r"""The ``selfprior-mj`` command (also ``python -m selfprior_mj``).

- ``selfprior-mj train``: the main job: train a run headless, evaluate it by the protocol of
  Fig. 8 with its controls, render its reaching video (:mod:`selfprior_mj.cli.train`;
  ``python train.py`` is the same command).
- ``selfprior-mj doctor``: versions, the chosen ``MUJOCO_GL``, and which offscreen backends render.
- ``selfprior-mj video``: a random-policy (babbling) episode with a sticker, as an MP4 or GIF;
  with ``--run RUN_DIR``, a trained agent's reaching episode with a live trace of its expected
  free energy under the frame.
- ``selfprior-mj evaluate RUN_DIR [RUN_DIR ...]``: the reaching protocol of the paper's Fig. 8
  (§4.2) over trained runs and evaluation seeds, with its controls: ``eval.json``,
  ``episodes.csv``, ``traces.npz`` and the figures (Fig. 8a, Fig. 8b, removal times).
- ``selfprior-mj grid``: a seed grid (the paper's Fig. 8b: 8 model seeds x 8 env seeds = 64
  experiments): trains every model seed, evaluates each on the env seeds and pools one report,
  in parallel on this machine's cores or, with ``--backend ray``, on Ray
  (:mod:`selfprior_mj.sweep`). Finished trials are skipped, interrupted ones resumed.
- ``selfprior-mj habituate RUN_DIR [RUN_DIR ...]``: beyond the paper: the habituation
  protocol (a sticker that stays at one place while the self-prior learns in temporal order,
  then a novel place) at one or more self-prior learning rates (:mod:`selfprior_mj.habituation`).
- ``selfprior-mj discrete``: the discrete experiment of §4.1 (:mod:`selfprior_mj.discrete`).
- ``selfprior-mj actor-offline RUN_DIR``: a probe: the actor-critic alone on a run's frozen
  models (:mod:`selfprior_mj.probes.offline`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from selfprior_mj.cli.doctor import doctor
from selfprior_mj.cli.evaluate import add_evaluate_arguments, evaluate
from selfprior_mj.cli.grid import add_grid_arguments, grid
from selfprior_mj.cli.habituate import add_habituate_arguments, habituate
from selfprior_mj.cli.probes import actor_offline, add_actor_offline_arguments
from selfprior_mj.cli.train import add_train_arguments, train
from selfprior_mj.cli.video import add_video_arguments, video
from selfprior_mj.render import backend

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="selfprior-mj", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    train_parser = commands.add_parser(
        "train", help="the main job: train a run headless, evaluate it, render its video"
    )
    add_train_arguments(train_parser)
    train_parser.set_defaults(handler=train)
    commands.add_parser("doctor", help="report versions and working render backends").set_defaults(
        handler=doctor
    )
    video_parser = commands.add_parser(
        "video", help="render a babbling episode with a sticker, or a trained agent's (--run)"
    )
    add_video_arguments(video_parser)
    video_parser.set_defaults(handler=video)
    evaluate_parser = commands.add_parser(
        "evaluate", help="the reaching protocol of Fig. 8 on trained runs, with its controls"
    )
    add_evaluate_arguments(evaluate_parser)
    evaluate_parser.set_defaults(handler=evaluate)
    grid_parser = commands.add_parser(
        "grid",
        help="train M model seeds, evaluate each on N env seeds, pool one report (Fig. 8b)",
    )
    add_grid_arguments(grid_parser)
    grid_parser.set_defaults(handler=grid)
    habituate_parser = commands.add_parser(
        "habituate",
        help="a sticker that stays at one place while the self-prior learns: habituation",
    )
    add_habituate_arguments(habituate_parser)
    habituate_parser.set_defaults(handler=habituate)
    offline_parser = commands.add_parser(
        "actor-offline",
        help="train a fresh actor-critic on a run's frozen world model and self-prior",
    )
    add_actor_offline_arguments(offline_parser)
    offline_parser.set_defaults(handler=actor_offline)
    commands.add_parser(
        "discrete",
        help="the discrete experiment of §4.1 (its options: selfprior-mj discrete --help)",
        add_help=False,
    )
    # listed for --help only: main() hands "discrete ..." to the experiment's own parser
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``selfprior-mj`` command."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["discrete"]:  # its own parser takes every option, --help included
        from selfprior_mj.discrete.__main__ import main as discrete_main

        return discrete_main(argv[1:])
    args = _parser().parse_args(argv)
    try:
        return args.handler(args)
    except (
        backend.RenderingUnavailable,
        FileNotFoundError,
        ValueError,
        KeyError,
        TypeError,
    ) as err:
        print(f"selfprior-mj {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
