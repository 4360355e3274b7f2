"""``selfprior-mj habituate RUN_DIR [RUN_DIR ...]``: the habituation protocol
(:mod:`selfprior_mj.habituation`) on trained runs, at one or more self-prior learning rates.

Each (run, rate) writes ``OUT/records/RUN/rate-R.json`` (the protocol's record with its settings
and provenance); a record that exists is read, not rerun, so an interrupted sweep goes on where
it stopped and two processes can share a sweep by splitting ``--rates``. Then the figures over
every record in ``OUT/records`` and ``OUT/table.md`` with their numbers.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from selfprior_mj.cli.common import add_threads, say

__all__ = ["add_habituate_arguments", "habituate"]


def _rates(text: str) -> list[float]:
    try:
        rates = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--rates takes comma-separated learning rates, e.g. 0,1e-4,1e-3; got {text!r}"
        ) from None
    if not rates or any(r < 0 for r in rates):
        raise argparse.ArgumentTypeError(f"--rates must be learning rates >= 0, got {text!r}")
    return rates


def _place(text: str) -> tuple[float, float]:
    try:
        along, across = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"a place is ALONG,ACROSS in metres from the grid's corner, e.g. 0.025,0.015; "
            f"got {text!r}"
        ) from None
    return along, across


def record_path(out: Path, run: str, behaviour: str, rate: float) -> Path:
    return out / "records" / run / f"{behaviour}-rate-{rate:g}.json"


def habituate(args: argparse.Namespace) -> int:
    import torch

    from selfprior_mj.evaluation.protocol import check_run_dir
    from selfprior_mj.habituation import (
        HabituationConfig,
        OnlineSettings,
        figures,
        load_replay,
        run_habituation,
    )
    from selfprior_mj.provenance import run_record
    from selfprior_mj.serialise import read_json, write_json
    from selfprior_mj.training.loop import load_checkpoint

    torch.set_num_threads(args.threads)
    runs = [check_run_dir(p) for p in args.runs]
    names = [p.resolve().name for p in runs]
    if len(set(names)) < len(names):
        raise ValueError(f"two runs share a name, so their records would collide: {names}")
    out = Path(args.out)
    for run, name in zip(runs, names, strict=True):
        for rate in args.rates:
            path = record_path(out, name, args.behaviour, rate)
            if path.exists():
                say(f"{path}: done, kept")
                continue
            config, model, _ = load_checkpoint(run, compile=args.compile)
            settings = HabituationConfig(
                familiar=args.familiar,
                novel=args.novel,
                stretch=args.stretch,
                reattach_after=args.reattach_after,
                trials=args.trials,
                attach_step=args.attach_step,
                episode_length=args.episode_length,
                probe_episodes=args.probe_episodes,
                probe_length=args.probe_length,
                behaviour=args.behaviour,
                check_every=args.check_every,
                check_trials=args.check_trials,
                online=OnlineSettings(rate=rate, window=args.window, every=args.every),
                seed=args.seed,
            )
            say(f"{name}: self-prior rate {rate:g}, {args.stretch}-step stretch")
            record = run_habituation(
                model,
                config.training.task,
                settings,
                config.training.babbling_bias or None,
                progress=not args.quiet,
                replay=load_replay(run, args.replay) if args.replay else None,
            )
            record |= {"run": name, "run_dir": str(run), **run_record()}
            path.parent.mkdir(parents=True, exist_ok=True)
            write_json(path, record)
    records = [read_json(p) for p in sorted((out / "records").glob("*/*-rate-*.json"))]
    if not records:
        return 0
    for behaviour in sorted({r["config"]["behaviour"] for r in records}):
        of = [r for r in records if r["config"]["behaviour"] == behaviour]
        for rate in sorted({r["config"]["online"]["rate"] for r in of}):
            same = [r for r in of if r["config"]["online"]["rate"] == rate]
            stem = f"{behaviour}-rate-{rate:g}"
            figures.plot_stretch(same, out / f"stretch-{stem}.png")
            figures.plot_profile(same, out / f"profile-{stem}.png")
            figures.plot_tests(same, out / f"tests-{stem}.png")
        figures.plot_rate_sweep(of, out / f"rate-sweep-{behaviour}.png")
    text = figures.table(records)
    (out / "table.md").write_text(text)
    print(text, end="")
    return 0


def add_habituate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="trained run directories")
    parser.add_argument("--out", required=True, help="output directory (records, figures)")
    parser.add_argument(
        "--rates",
        type=_rates,
        default=[1e-3],
        help="self-prior learning rates, comma-separated (default 1e-3, Table 3's; 0 freezes "
        "the self-prior: the control)",
    )
    parser.add_argument(
        "--stretch", type=int, default=3000, help="steps with the sticker at the familiar place"
    )
    parser.add_argument(
        "--reattach-after",
        type=int,
        default=25,
        help="steps after each removal before the caregiver puts the sticker back",
    )
    parser.add_argument(
        "--behaviour",
        choices=("babbler", "agent"),
        default="babbler",
        help="who acts in the stretch: the training babbler (as in §4.1's adaptation phase) or "
        "the agent itself",
    )
    parser.add_argument("--trials", type=int, default=8, help="test episodes per place")
    parser.add_argument(
        "--check-every", type=int, default=500, help="steps of the stretch between checks"
    )
    parser.add_argument(
        "--check-trials", type=int, default=4, help="test episodes per place at each check"
    )
    parser.add_argument(
        "--episode-length", type=int, default=500, help="steps of each test episode"
    )
    parser.add_argument(
        "--attach-step", type=int, default=100, help="test episodes: the step the sticker goes on"
    )
    parser.add_argument(
        "--window", type=int, default=1000, help="steps of recent experience it learns from"
    )
    parser.add_argument("--every", type=int, default=10, help="steps between online updates")
    parser.add_argument(
        "--familiar",
        type=_place,
        help="ALONG,ACROSS (m): the familiar place (default 25 mm along)",
    )
    parser.add_argument(
        "--novel", type=_place, help="ALONG,ACROSS (m): the novel place (default 55 mm along)"
    )
    parser.add_argument(
        "--probe-episodes",
        type=int,
        default=4,
        help="babbling episodes per probe set (the sensations the self-prior is scored on)",
    )
    parser.add_argument("--probe-length", type=int, default=250, help="steps of each")
    parser.add_argument(
        "--replay",
        type=int,
        default=200,
        help="the run's last N episodes, which the actor-critic keeps imagining from as in "
        "training (0: only the stretch's own states)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the stretch")
    parser.add_argument(
        "--compile",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="torch.compile the updates (default: as the run was trained)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    add_threads(parser)
