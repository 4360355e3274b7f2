"""The main job of selfprior-mj: train the deep active-inference agent headless, evaluate it,
and render a reaching video.

    python train.py                                  # the cpu preset, from scratch
    python train.py --preset paper --set training.device=cuda
    python train.py --set training.episodes=120 --set efe.information_gain=0.1
    python train.py --resume runs/cpu-seed0          # carry on after Ctrl-C or a kill

A run goes to ``runs/<preset>-seed<seed>`` unless ``--run-dir`` says otherwise. It holds the
resolved config, seed, versions and git commit, TensorBoard logs (``tensorboard --logdir runs``),
checkpoints, periodic evaluations and, at the end, ``eval.json``: reach and removal rates on 16
evaluation seeds (sticker at step 100, 500-step episodes) for the trained agent, the untrained
agent and a random policy. The reaching video goes to ``videos/``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from selfprior_mj import config as configs
from selfprior_mj.evaluation.diagnostics import (
    decoded_sticker,
    efe_of_scripted_reach,
    self_prior_by_distance,
    self_prior_by_frame_type,
    sticker_in_imagination,
)
from selfprior_mj.evaluation.evaluate import agent_policy, evaluate_policy, random_policy
from selfprior_mj.evaluation.protocol import ProtocolConfig, evaluate_runs, write_outputs
from selfprior_mj.training import NonFiniteLoss, extend, load_checkpoint, train

EVAL_SEEDS = range(16)


def _frame_types(agent, config, seeds) -> dict[str, float]:
    """Self-prior log-density of babbling frames by what the skin shows (evaluation only)."""
    if config.efe.self_prior <= 0:
        return {}
    result = self_prior_by_frame_type(
        agent, config.training.task, seeds, babbling_bias=config.training.babbling_bias or None
    )
    return {f"self_prior/{name}": value["log_prob"] for name, value in result.items()}


def _decoded_sticker(agent, config) -> dict[str, float]:
    """The world model's decoded touch on a visible sticker (1: drawn, 0: ignored)."""
    result = decoded_sticker(
        agent, config.training.task, babbling_bias=config.training.babbling_bias or None
    )
    return {"world_model/decoded_sticker": result["intensity"]}


def _scripted_reach(agent, config, seeds) -> dict[str, float]:
    """What the model's EFE says of scripted reaches and removals (evaluation only)."""
    out = {}
    for travel in ("lifted", "skin"):
        result = efe_of_scripted_reach(agent, config.training.task, seeds, travel=travel)
        out |= {f"scripted_reach_{travel}/{k}": v for k, v in result.items() if k != "episodes"}
    return out


def _sticker_in_imagination(agent, config, seeds) -> dict[str, float]:
    """Whether imagination keeps the sticker when the hand keeps still or moves away."""
    result = sticker_in_imagination(agent, config.training.task, seeds)
    return {f"world_model/sticker_in_imagination/{k}": v for k, v in result.items()}


def _periodic_eval(agent, config, done) -> dict:
    seeds = range(config.training.eval_episodes)
    result = evaluate_policy(agent_policy(agent), config.training.task, seeds)
    return {
        "episodes_done": done["episodes"],
        "updates": done["updates"],
        "hours": done["seconds"] / 3600,
        **{k: v for k, v in result.items() if k != "episodes"},
        **_frame_types(agent, config, seeds),
        **_decoded_sticker(agent, config),
        **_scripted_reach(agent, config, seeds),
        **_sticker_in_imagination(agent, config, seeds),
    }


def _summary(name: str, result: dict) -> str:
    line = (
        f"  {name:<15} reach {100 * result['reach_rate']:5.1f}%   removal "
        f"{100 * result['removal_rate']:5.1f}%   hand over the grid "
        f"{100 * result['on_grid']:4.1f}% of steps"
    )
    if "reversals" not in result:  # baselines measured before the diagnostic existed
        return line
    kept_on = [
        e for e in result["episodes"] if e["reached_at"] is not None and e["removed_at"] is None
    ]
    streaks = ", ".join(str(e["longest_in_reach"]) for e in kept_on) or "-"
    line = (
        f"{line}, turning back {100 * result['reversals']:4.1f}% of steps; "
        f"reached and not removed: {len(kept_on)} (longest in reach: {streaks} steps)"
    )
    if "home_spread_mm" in result:
        groups = ", ".join(map(str, result["unreached_rest_groups"])) or "-"
        line += (
            f"\n  {'':<15} at attachment the hand is {result['home_spread_mm']:.1f} mm from one "
            f"place (median); never reached: {sum(result['unreached_rest_groups'])}, ending in "
            f"groups (6 mm) of {groups}"
        )
    return line


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="cpu", choices=sorted(configs.PRESETS))
    parser.add_argument("--seed", type=int, default=0)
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
    parser.add_argument("--eval-seeds", type=int, default=len(EVAL_SEEDS))
    args = parser.parse_args(argv)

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
    except (ValueError, FileNotFoundError) as err:
        print(f"train.py: error: {err}", file=sys.stderr)
        return 2

    seeds = range(args.eval_seeds)
    if not args.resume:
        from selfprior_mj import tasks
        from selfprior_mj.training.agent import SelfPriorAgent

        torch.manual_seed(args.seed)
        env = tasks.load(config.training.task)
        untrained = SelfPriorAgent(config, env.observation_spec(), env.action_spec())
        print(f"run directory: {run_dir}  (preset {config.preset}, seed {args.seed})")
        try:
            run_dir.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            print(
                f"train.py: error: {run_dir} exists; pass --resume {run_dir} or --run-dir",
                file=sys.stderr,
            )
            return 2
        print("evaluating the untrained agent and a random policy ...")
        baseline = {
            "untrained": evaluate_policy(agent_policy(untrained), config.training.task, seeds),
            "random": evaluate_policy(random_policy, config.training.task, seeds),
        }
        (run_dir / "eval_baselines.json").write_text(json.dumps(baseline, indent=2) + "\n")
    start = time.perf_counter()
    try:
        train(
            config, run_dir, seed=args.seed, resume=bool(args.resume), evaluate_fn=_periodic_eval
        )
    except KeyboardInterrupt:
        print(f"\ninterrupted; continue with: python train.py --resume {run_dir}", file=sys.stderr)
        return 130
    except NonFiniteLoss as err:
        print(f"train.py: stopped: {err}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - start

    _, agent, checkpoint = load_checkpoint(run_dir)
    baseline = json.loads((run_dir / "eval_baselines.json").read_text())
    trained = evaluate_policy(agent_policy(agent), config.training.task, seeds)
    # Appendix A.3: the policy network outputs a Gaussian "and samples from this distribution";
    # the mean action is the noise-free view of the same policy. Both are reported.
    sampled = evaluate_policy(
        agent_policy(agent, deterministic=False), config.training.task, seeds
    )
    report = {
        "trained": trained,
        "trained_sampled": sampled,
        **baseline,
        "training_hours": checkpoint["progress"]["seconds"] / 3600,
        "updates": checkpoint["progress"]["updates"],
        "episodes": checkpoint["progress"]["episodes"],
        "self_prior_by_frame_type": _frame_types(agent, config, seeds),
        **_decoded_sticker(agent, config),
        "efe_of_scripted_reach": {
            travel: efe_of_scripted_reach(agent, config.training.task, seeds[:8], travel=travel)
            for travel in ("lifted", "skin")
        },
        "self_prior_by_distance": (
            self_prior_by_distance(agent, config.training.task, seeds[:8])
            if config.efe.self_prior > 0
            else {}
        ),
        "sticker_in_imagination": sticker_in_imagination(agent, config.training.task, seeds[:8]),
    }
    (run_dir / "eval.json").write_text(json.dumps(report, indent=2) + "\n")
    print(
        f"\ntrained {report['episodes']} episodes, {report['updates']} updates, "
        f"{report['training_hours'] * 60:.1f} min of training (this call {wall / 60:.1f} min)"
    )
    print(
        f"evaluation on {len(seeds)} seeds (sticker at step 100, reach/removal within 400 steps):"
    )
    for name in ("trained", "trained_sampled", "untrained", "random"):
        print(_summary(name, report[name]))
    print(f"wrote {run_dir / 'eval.json'}")
    for name, value in report["self_prior_by_frame_type"].items():
        print(f"  {name:<36} {value:8.1f} nats")
    print(
        f"  world model's decoded touch on a visible sticker: "
        f"{report['world_model/decoded_sticker']:.2f} (truth 1; ~0: it ignores the sticker)"
    )
    for travel, scripted in report["efe_of_scripted_reach"].items():
        print(
            f"  EFE along a scripted reach ({travel}): before {{before:.1f}}, attached "
            "{attached:.1f}, after removal {after:.1f} (never stickered "
            "{after_never_attached:.1f}); reaching pays in imagination in {pays:.0%} of "
            "episodes".format(**scripted, pays=scripted["reach_pays"])
        )
    by_distance = report["self_prior_by_distance"]
    if by_distance:
        print("  hand held on the skin d mm from the sticker: self-prior log p / actor's approach")
        print(
            "    "
            + "  ".join(
                f"{d:.0f} mm: {p:+.1f} / {a:+.1f} mm"
                for d, p, a in zip(
                    by_distance["distances_mm"],
                    by_distance["log_prob"],
                    by_distance["approach_mm"],
                    strict=True,
                )
            )
        )
    memory = report["sticker_in_imagination"]
    print(
        "  the sticker 20 mm from the pressed hand, decoded (truth 1): posterior {posterior:.2f}, "
        "after 15 imagined steps of keeping still {still:.2f}, of moving away {moved:.2f}".format(
            **memory
        )
    )
    # The protocol of Fig. 8 on the same seeds: EFE per step, figures, CSV (evaluation/).
    protocol = evaluate_runs([run_dir], ProtocolConfig(seeds=tuple(seeds)), progress=False)
    paths = write_outputs(protocol, run_dir / "evaluation")
    print("the protocol with its controls (training babbler, random, phantom sticker):")
    print(paths["table"].read_text(), end="")
    print(f"wrote {', '.join(str(p) for p in paths.values())}")

    if not args.no_video:
        from selfprior_mj import tasks
        from selfprior_mj.evaluation.evaluate import EVAL_SEED_BASE, Agent
        from selfprior_mj.render.video import record_episode

        reached = [r["seed"] for r in trained["episodes"] if r["removed_at"] is not None]
        seed = reached[0] if reached else 0
        env = tasks.load(
            config.training.task, seed=EVAL_SEED_BASE + seed, attach_step=100, episode_length=500
        )
        path = Path("videos") / f"reaching_{run_dir.name}.mp4"
        actor = Agent(agent)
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
    return 0


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    sys.exit(main())
