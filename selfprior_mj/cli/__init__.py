r"""The ``selfprior-mj`` command (also ``python -m selfprior_mj``).

- ``selfprior-mj train``: the main job: train a run headless, evaluate it by the protocol of
  Fig. 8 with its controls, render its reaching video (:mod:`selfprior_mj.cli.train`;
  ``python train.py`` is the same command).
- ``selfprior-mj doctor``: versions, the chosen ``MUJOCO_GL``, and which offscreen backends render.
- ``selfprior-mj video``: a random-policy (babbling) episode with a sticker, as an MP4 or GIF;
  with ``--run RUN_DIR``, a trained agent's reaching episode with a live trace of its expected
  free energy under the frame.
- ``selfprior-mj evaluate RUN_DIR [RUN_DIR ...]``: the reaching protocol of the paper's Fig. 8
  (§4.2) over trained runs and evaluation seeds, against a random policy: ``eval.json``,
  ``episodes.csv``, ``traces.npz`` and the figures (Fig. 8a, Fig. 8b, removal times).
- ``selfprior-mj grid``: a seed grid (the paper's Fig. 8b: 8 model seeds x 8 env seeds = 64
  experiments): trains every model seed, evaluates each on the env seeds and pools one report,
  in parallel on this machine's cores or, with ``--backend ray``, on Ray
  (:mod:`selfprior_mj.sweep`). Finished trials are skipped, interrupted ones resumed.
- ``selfprior-mj discrete``: the discrete experiment of §4.1 (:mod:`selfprior_mj.discrete`).
- ``selfprior-mj actor-offline RUN_DIR``: a probe: the actor-critic alone on a run's frozen
  models (:mod:`selfprior_mj.probes.offline`).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import math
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


def evaluate(args: argparse.Namespace) -> int:
    """Runs the Fig. 8 protocol on trained runs and writes its outputs."""
    import torch

    from selfprior_mj.evaluation import evaluate_runs, write_outputs
    from selfprior_mj.run_dir import RunDir

    runs = [RunDir(run).check_trained().root for run in args.runs]  # fail before anything runs
    torch.set_num_threads(args.threads)
    config = _protocol_config(args, args.seeds, "--seeds", record_tactile=True)
    result = evaluate_runs(runs, config, progress=not args.quiet)
    paths = write_outputs(result, args.out)
    print(
        f"{len(result.runs)} run(s) x {args.seeds} seeds; sticker on at step "
        f"{config.attach_step}, touch and removal counted within {config.reach_window} steps; "
        f"{100 * config.confidence:g}% intervals (Wilson for rates, bootstrap for means):"
    )
    for policy, summary in result.summary().items():
        print(_protocol_line(policy, summary))
    print(f"wrote {', '.join(str(p) for p in paths.values())}")
    return 0


def _protocol_config(args: argparse.Namespace, seeds: int, flag: str, **extra):
    """The evaluation options shared by ``evaluate`` and ``grid``, as a ``ProtocolConfig``."""
    from selfprior_mj.evaluation.protocol import ProtocolConfig

    if seeds < 1:
        raise ValueError(f"{flag} must be at least 1, got {seeds}")
    if args.first_seed < 0:
        raise ValueError(f"--first-seed must be at least 0, got {args.first_seed}")
    return ProtocolConfig(
        seeds=tuple(range(args.first_seed, args.first_seed + seeds)),
        attach_step=args.attach_step,
        episode_length=args.episode_length,
        reach_window=args.reach_window or args.episode_length - args.attach_step,
        quick_window=args.quick_window,
        baselines=not args.no_baselines,
        phantom=not args.no_phantom,
        deterministic=not args.stochastic,
        **extra,
    )


def grid(args: argparse.Namespace) -> int:
    """Runs a seed grid; exit code 1 when a trial of this call failed or was killed."""
    from selfprior_mj.sweep import BackendUnavailable, GridBusy, GridSpec, make_backend
    from selfprior_mj.sweep.grid import parse_seeds, run_grid

    protocol = _protocol_config(args, args.env_seeds, "--env-seeds")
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
            log=None if args.quiet else _say,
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
            print(_protocol_line(policy, summary))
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


def _say(line: str) -> None:
    print(line, flush=True)


def _interval(stat: dict, scale: float = 1.0, unit: str = "") -> str:
    if stat.get("mean", stat.get("rate")) is None:
        return "n/a"
    value = stat.get("rate", stat.get("mean"))
    low, high = stat["ci"]
    return f"{scale * value:.1f}{unit} [{scale * low:.1f}, {scale * high:.1f}]"


def _protocol_line(policy: str, s: dict) -> str:
    median = s["median_time_to_touch"]
    line = (
        f"  {policy:<7} reach {_interval(s['reach_rate'], 100, '%')}  removal "
        f"{_interval(s['removal_rate'], 100, '%')}  time to removal "
        f"{_interval(s['time_to_removal'])} (n={s['time_to_removal']['n']})"
        f"\n          reach within the quick window {_interval(s['quick_reach_rate'], 100, '%')}"
        f", median time to touch {'beyond the window' if median is None else f'{median:g}'}"
    )
    spread = [
        f"{name.split('_')[0]} {100 * o['lowest']:.0f}-{100 * o['highest']:.0f}% "
        f"(two-stage bootstrap {100 * o['ci'][0]:.0f}-{100 * o['ci'][1]:.0f}%)"
        for name in ("reach_rate", "removal_rate")
        if (o := s[name].get("over_runs"))
    ]
    if spread:
        line += f"\n          over {s['reach_rate']['over_runs']['runs']} runs: " + "; ".join(
            spread
        )
    starts = [
        f"{name.replace('_', ' ')} {g['reach_rate']['k']}/{g['reach_rate']['n']} reach, "
        f"{g['removal_rate']['k']}/{g['removal_rate']['n']} removal"
        for name, g in s.get("by_start", {}).items()
        if g["reach_rate"]["n"]
    ]
    if starts:
        line += "\n          hand at attachment: " + "; ".join(starts)
    if s.get("closest_mm", {}).get("n"):
        line += (
            f"\n          closest to the sticker {_interval(s['closest_mm'])} mm (mean), turning "
            f"back on {_interval(s['reversals'], 100, '%')} of steps"
        )
    if s["efe_before_attach"]["n"]:
        line += (
            f"\n          EFE before {_interval(s['efe_before_attach'])}, sticker on "
            f"{_interval(s['efe_while_attached'])}, after removal "
            f"{_interval(s['efe_after_removal'])}"
        )
    return line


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
    _add_threads(parser)


def _add_threads(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads for the agent (default 1: acting one step at a time is fastest so)",
    )


def _add_protocol_arguments(parser: argparse.ArgumentParser) -> None:
    """The evaluation protocol's options, shared by ``evaluate`` and ``grid``."""
    parser.add_argument(
        "--attach-step", type=int, default=100, help="step at which the sticker is attached"
    )
    parser.add_argument("--episode-length", type=int, default=500, help="steps per episode")
    parser.add_argument(
        "--reach-window",
        type=int,
        help="steps after attachment in which touch and removal count (default: the rest of "
        "the episode)",
    )
    parser.add_argument(
        "--first-seed",
        type=int,
        default=0,
        help="first evaluation seed k (env seed 10**6 + k); the README names the development "
        "and confirmation seeds",
    )
    parser.add_argument(
        "--quick-window",
        type=int,
        default=50,
        help="'reach within' this many steps of attachment, the measure of goal-directedness",
    )
    parser.add_argument(
        "--no-baselines",
        "--no-random",
        dest="no_baselines",
        action="store_true",
        help="skip the random policy and the training babbler",
    )
    parser.add_argument(
        "--no-phantom", action="store_true", help="skip each agent's phantom-sticker control"
    )
    parser.add_argument(
        "--stochastic", action="store_true", help="sample the agent's actions (default: mean)"
    )


def add_evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the Fig. 8 evaluation protocol."""
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="trained run directories")
    parser.add_argument("--seeds", type=int, default=16, help="evaluation seeds per run")
    parser.add_argument("--out", required=True, help="output folder (created if needed)")
    _add_protocol_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_threads(parser)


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
    _add_protocol_arguments(parser)
    parser.add_argument(
        "--heartbeat",
        type=float,
        default=300.0,
        metavar="SECONDS",
        help="report each running trial's episodes this often (default 300)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress output")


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
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_threads(parser)


def discrete(args: argparse.Namespace) -> int:
    """The discrete experiment, with its own arguments (``selfprior-mj discrete --help``)."""
    from selfprior_mj.discrete.__main__ import main as discrete_main

    return discrete_main(args.arguments)


def _parser() -> argparse.ArgumentParser:
    from selfprior_mj.cli.train import add_train_arguments, train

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
        "evaluate", help="the reaching protocol of Fig. 8 on trained runs, against random"
    )
    add_evaluate_arguments(evaluate_parser)
    evaluate_parser.set_defaults(handler=evaluate)
    grid_parser = commands.add_parser(
        "grid",
        help="train M model seeds, evaluate each on N env seeds, pool one report (Fig. 8b)",
    )
    add_grid_arguments(grid_parser)
    grid_parser.set_defaults(handler=grid)
    offline_parser = commands.add_parser(
        "actor-offline",
        help="train a fresh actor-critic on a run's frozen world model and self-prior",
    )
    add_actor_offline_arguments(offline_parser)
    offline_parser.set_defaults(handler=actor_offline)
    discrete_parser = commands.add_parser(
        "discrete",
        help="the discrete experiment of §4.1 (its options: selfprior-mj discrete --help)",
        add_help=False,
    )
    discrete_parser.add_argument("arguments", nargs=argparse.REMAINDER)
    discrete_parser.set_defaults(handler=discrete)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``selfprior-mj`` command."""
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
