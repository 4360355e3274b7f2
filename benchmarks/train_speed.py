"""Training and acting speed of the deep agent: the eager and the optimised update, and acting.

For each preset, fills a replay with babbling episodes of its task, then times ``agent.update``
(world model, self-prior, imagination, utility and actor) on that preset's batch (``cpu``:
B = 16, L = 32, 128 imagination starts; ``paper``: B = 50, L = 50, all 2,500 starts, H = 15),
in one run and on the same batches:

- ``eager, 1 thread``: the update as it ran before ``training.compile`` and two threads;
- ``eager``: ``training.compile=false`` on ``--threads`` threads (the debugging path);
- ``optimised``: ``training.compile=true`` on ``--threads`` threads (the ``cpu`` preset's path),
  with the one-off compilation time reported apart;

and, for ``cpu``, the model-only update of pretraining. Then the agent's acting step at batch
1 (encode, posterior, actor; without and with scoring the state's EFE). Medians of
``--repeats`` after warm-up; ratios are of medians measured in this run.

    python benchmarks/train_speed.py                       # cpu and paper, 2 threads
    python benchmarks/train_speed.py --presets cpu --threads 1
    python benchmarks/train_speed.py --device cuda --presets paper
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from selfprior_mj import tasks
from selfprior_mj.config import apply_overrides, preset
from selfprior_mj.policy import Agent
from selfprior_mj.training.agent import SelfPriorAgent
from selfprior_mj.training.loop import EpisodePlan, collect, make_envs
from selfprior_mj.training.replay import Replay


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def _median_seconds(fn, repeats: int, warmup: int = 1) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _replay(config) -> Replay:
    envs = make_envs(config, seed=0)[:2]
    torch.manual_seed(0)
    agent = SelfPriorAgent(config, envs[0].observation_spec(), envs[0].action_spec())
    rng = np.random.default_rng(0)
    replay = Replay(8)
    for _ in range(2):
        plans = [EpisodePlan("random", None if i else 10) for i in range(len(envs))]
        episodes, _ = collect(agent, envs, plans, config, rng)
        for episode in episodes:
            replay.add(episode)
    return replay


def _time_updates(config, replay, device, threads, repeats, behaviour=True) -> tuple[float, float]:
    """(first call, median of later calls) in seconds, on the batches of a fixed stream."""
    torch.set_num_threads(threads)
    env = tasks.load(config.training.task)
    torch.manual_seed(0)
    agent = SelfPriorAgent(config, env.observation_spec(), env.action_spec()).to(device)
    rng = np.random.default_rng(0)
    t = config.training

    def update() -> None:
        agent.update(replay.sample(t.batch, t.length, rng), rng, behaviour=behaviour)
        _sync(device)

    start = time.perf_counter()
    update()
    first = time.perf_counter() - start
    return first, _median_seconds(update, repeats)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["cpu", "paper"])
    parser.add_argument("--threads", type=int, default=2, help="threads of eager and optimised")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="override a config value of every preset timed (repeatable), as train.py does",
    )
    args = parser.parse_args()
    print(
        f"torch {torch.__version__}, device {args.device}, {args.threads} thread(s) for eager "
        "and optimised; seconds per update, medians"
    )
    if args.set:
        print("overrides: " + ", ".join(args.set))
    header = (
        f"{'preset':<8} {'update':<11} {'eager 1 thr':>11} {'eager':>8} {'optimised':>10} "
        f"{'ratio':>6} {'vs 1 thr':>8} {'compile':>8}"
    )
    print(header)
    print("-" * len(header))
    for name in args.presets:
        base = apply_overrides(preset(name), [*args.set, f"training.device={args.device}"])
        replay = _replay(base)
        repeats = args.repeats if name != "paper" else max(2, args.repeats // 3)
        kinds = [("full", True)] + ([("model-only", False)] if name == "cpu" else [])
        for kind, behaviour in kinds:
            eager = apply_overrides(base, ["training.compile=false"])
            optimised = apply_overrides(base, ["training.compile=true"])
            one = (
                _time_updates(eager, replay, args.device, 1, repeats, behaviour)[1]
                if args.device == "cpu"
                else float("nan")
            )
            _, plain = _time_updates(eager, replay, args.device, args.threads, repeats, behaviour)
            first, fast = _time_updates(
                optimised, replay, args.device, args.threads, repeats, behaviour
            )
            print(
                f"{name:<8} {kind:<11} {one:11.3f} {plain:8.3f} {fast:10.3f} "
                f"{plain / fast:5.2f}x {one / fast:7.2f}x {first - fast:7.0f}s",
                flush=True,
            )
    t = preset("cpu").training
    torch.set_num_threads(1)
    config = preset("cpu")
    env = tasks.load(config.training.task, seed=0)
    model = SelfPriorAgent(config, env.observation_spec(), env.action_spec())
    time_step = env.reset()
    for track in (False, True):
        agent = Agent(model, track_efe=track)

        def act(agent: Agent = agent) -> None:
            for _ in range(100):
                agent.act(time_step)

        ms = _median_seconds(act, args.repeats) * 10
        label = "act + EFE of the state" if track else "act"
        target = "  [target <= 1 ms]" if not track else ""
        print(f"acting at batch 1, 1 thread ({label}): {ms:.2f} ms{target}")
    print(
        f"(a cpu run: {t.pretrain_updates} model-only updates, then "
        f"{t.updates_per_episode * t.envs} full updates per {t.envs} episodes)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
