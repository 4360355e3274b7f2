"""``selfprior-mj train`` (and ``python train.py``): the main job. Trains the deep
active-inference agent headless, evaluates it by the protocol of Fig. 8 with its controls, and
renders a reaching video.

    selfprior-mj train                                  # the cpu preset, from scratch
    selfprior-mj train --preset paper --set training.device=cuda
    selfprior-mj train --set training.episodes=120 --set efe.information_gain=0.1
    selfprior-mj train --resume runs/cpu-seed0          # carry on after Ctrl-C or a kill
    selfprior-mj train --probes                         # with the research probes

A run goes to ``runs/<preset>-seed<seed>`` unless ``--run-dir`` says otherwise (its layout:
:mod:`selfprior_mj.run_dir`). Every ``training.eval_every`` episodes the agent is scored on
``training.eval_episodes`` evaluation seeds (``eval.jsonl``; with ``--probes`` the research
probes too). At the end, the protocol runs on ``--eval-seeds`` evaluation seeds (sticker on at
step 100, reach and removal within 400 steps) for the agent, the agent sampling its actions, its
phantom, the random policy and the training babbler: one record, ``evaluation/eval.json``, with
its table and figures. The reaching video goes to ``videos/``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

__all__ = ["STAGES", "add_train_arguments", "stage_report", "train"]


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    from selfprior_mj import config as configs

    parser.add_argument("--preset", default="cpu", choices=sorted(configs.PRESETS))
    parser.add_argument("--seed", type=int, default=0, help="the training seed")
    parser.add_argument("--run-dir", type=Path, help="default: runs/<preset>-seed<seed>")
    parser.add_argument("--resume", type=Path, metavar="RUN_DIR", help="continue a run")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="override a config value (repeatable)",
    )
    parser.add_argument(
        "--episodes",
        type=int,
        metavar="N",
        help="with --resume: lengthen the run to N episodes in all (recorded in run.json)",
    )
    parser.add_argument("--no-video", action="store_true", help="skip the reaching video")
    parser.add_argument(
        "--eval-seeds",
        type=int,
        default=16,
        help="evaluation seeds 0..N-1 of the final protocol (the README's development seeds)",
    )
    parser.add_argument(
        "--probes",
        action="store_true",
        help="run the research probes (selfprior_mj.probes) beside each periodic evaluation "
        "and once at the end (probes.json)",
    )


def _error(message: str) -> int:
    print(f"selfprior-mj train: error: {message}", file=sys.stderr)
    return 2


def _periodic(probes: bool):
    """The hook ``training.train`` calls every ``eval_every`` episodes."""
    from selfprior_mj.evaluation import ProtocolConfig, headline, score
    from selfprior_mj.policy import agent_policy

    def evaluate(agent, config, done) -> dict:
        seeds = range(config.training.eval_episodes)
        record = {
            "episodes_done": done["episodes"],
            "updates": done["updates"],
            "hours": done["seconds"] / 3600,
            **headline(
                score(agent_policy(agent), ProtocolConfig(task=config.training.task, seeds=seeds))
            ),
        }
        if probes:
            from selfprior_mj import probes as research

            record |= research.periodic(agent, config, seeds)
        return record

    return evaluate


STAGES = (
    "compilation",
    "pretraining",
    "training",
    "periodic evaluation",
    "final evaluation",
    "probes",
    "video",
)
"""The stages of the main job, in the order they first come (``stage_report``)."""


def stage_report(stages: dict[str, float], machine: str) -> str:
    """Where a run's wall time went, stage by stage, in minutes, with the machine.

    >>> print(stage_report({"training": 600.0, "compilation": 90.0}, "2 cores, CPU X"))
    where the time went (2 cores, CPU X):
      compilation           1.5 min
      training             10.0 min
      total                11.5 min
    """
    lines = [f"where the time went ({machine}):"]
    for stage in sorted(stages, key=lambda s: STAGES.index(s) if s in STAGES else len(STAGES)):
        if stages[stage] >= 0.05:  # a stage that took no time is not one the run had
            lines.append(f"  {stage:<20}{stages[stage] / 60:5.1f} min")
    lines.append(f"  {'total':<20}{sum(stages.values()) / 60:5.1f} min")
    return "\n".join(lines)


def train(args: argparse.Namespace) -> int:
    """Trains (or resumes) a run, evaluates it, and renders its video."""
    from selfprior_mj import config as configs
    from selfprior_mj.evaluation import ProtocolConfig, evaluate_runs, write_outputs
    from selfprior_mj.provenance import describe_machine
    from selfprior_mj.run_dir import RunDir
    from selfprior_mj.training import NonFiniteLoss, StageClock, extend, load_checkpoint
    from selfprior_mj.training import train as train_run

    try:
        if args.resume:
            run_dir = args.resume
            config, _, _ = load_checkpoint(run_dir)
            if args.set:
                raise ValueError(
                    "--set cannot change a run being resumed (its config is fixed; "
                    "--episodes N lengthens it)"
                )
            if args.episodes is not None:
                config = extend(run_dir, args.episodes)
        else:
            if args.episodes is not None:
                raise ValueError(
                    "--episodes lengthens a resumed run; for a new one use --set "
                    "training.episodes=N"
                )
            config = configs.apply_overrides(configs.preset(args.preset), args.set)
            run_dir = args.run_dir or Path("runs") / f"{config.preset}-seed{args.seed}"
            if RunDir(run_dir).root.exists():
                raise FileExistsError(f"{run_dir} exists; pass --resume {run_dir} or --run-dir")
    except (ValueError, FileNotFoundError, FileExistsError) as err:
        return _error(str(err))

    run = RunDir(run_dir)
    if not args.resume:
        print(f"run directory: {run_dir}  (preset {config.preset}, seed {args.seed})")
    start = time.perf_counter()
    try:
        train_run(
            config,
            run_dir,
            seed=args.seed,
            resume=bool(args.resume),
            evaluate_fn=_periodic(args.probes),
        )
    except KeyboardInterrupt:
        print(
            f"\ninterrupted; continue with: selfprior-mj train --resume {run_dir}",
            file=sys.stderr,
        )
        return 130
    except NonFiniteLoss as err:
        print(f"selfprior-mj train: stopped: {err}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - start

    _, agent, checkpoint = load_checkpoint(run_dir)
    progress = checkpoint["progress"]
    print(
        f"\ntrained {progress['episodes']} episodes, {progress['updates']} updates, "
        f"{progress['seconds'] / 60:.1f} min of training (this call {wall / 60:.1f} min)"
    )
    # The training's stages cover every call of the run (the checkpoint carries them); the
    # ones below are this call's.
    stages = dict(progress.get("stages", {}))
    clock = StageClock(stages)
    seeds = tuple(range(args.eval_seeds))
    with clock("final evaluation"):
        protocol = evaluate_runs(
            [run_dir], ProtocolConfig(seeds=seeds, sampled=True), progress=False
        )
        paths = write_outputs(protocol, run.evaluation)
    print(
        f"the protocol on evaluation seeds 0-{len(seeds) - 1} (sticker on at step 100, reach "
        "and removal within 400 steps), with its controls (training babbler, random, phantom):"
    )
    print(paths["table"].read_text(), end="")
    print(f"wrote {', '.join(str(p) for p in paths.values())}")

    if args.probes:
        from selfprior_mj import probes as research

        with clock("probes"):
            report = research.final(agent, config, seeds)
        run.write_json(run.probes, report)
        print(research.describe(report))
        print(f"wrote {run.probes}")

    if not args.no_video:
        from selfprior_mj.evaluation import evaluation_env
        from selfprior_mj.policy import Agent
        from selfprior_mj.render.video import record_episode

        agent_episodes = protocol.of("agent")
        removed = [e.seed for e in agent_episodes if e.metrics["removed"]]
        seed = removed[0] if removed else 0
        env = evaluation_env(config.training.task, seed, attach_step=100, episode_length=500)
        path = Path("videos") / f"reaching_{run.name}.mp4"
        actor = Agent(agent)
        with clock("video"):
            summary = record_episode(
                env,
                actor.act,
                path,
                progress=False,
                trace=lambda: actor.expected_free_energy["total"],
            )
        print(
            f"wrote {path} (eval seed {seed}: sticker on at t={summary['sticker_attached_at']}, "
            f"removed at t={summary['sticker_removed_at']})"
        )
    print(stage_report(stages, describe_machine()))
    return 0
