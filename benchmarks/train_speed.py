"""Training and acting speed of the deep agent: updates/s per preset and acting latency.

Fills a replay with babbling episodes of each preset's task, then times ``agent.update`` (world
model, self-prior, imagination, utility and actor) on that preset's batch (``cpu``: B = 16,
L = 32, 128 imagination starts; ``paper``: B = 50, L = 50, all 2,500 starts, H = 15), and the
agent's acting step at batch 1 (encode, posterior, actor; without and with scoring the state's
EFE). Medians of ``--repeats`` after one warm-up.

    python benchmarks/train_speed.py [--presets cpu paper] [--threads 1] [--device cpu]
    python benchmarks/train_speed.py --presets cpu --set self_prior.representation=decoded

Issue 4's target: acting <= 1 ms at batch 1.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from selfprior_mj import tasks
from selfprior_mj.config import apply_overrides, preset
from selfprior_mj.evaluation.evaluate import Agent
from selfprior_mj.training.agent import SelfPriorAgent
from selfprior_mj.training.loop import EpisodePlan, collect, make_envs
from selfprior_mj.training.replay import Replay


def _median_seconds(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["cpu", "paper"])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="override a config value of every preset timed (repeatable), as train.py does",
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} thread(s), device {args.device}")
    if args.set:
        print("overrides: " + ", ".join(args.set))
    for name in args.presets:
        config = apply_overrides(preset(name), args.set)
        envs = make_envs(config, seed=0)[:2]
        env = envs[0]
        agent = SelfPriorAgent(config, env.observation_spec(), env.action_spec()).to(args.device)
        rng = np.random.default_rng(0)
        replay = Replay(8)
        for _ in range(2):
            plans = [EpisodePlan("random", None if i else 10) for i in range(len(envs))]
            episodes, _ = collect(agent.cpu(), envs, plans, config, rng)
            for episode in episodes:
                replay.add(episode)
        agent.to(args.device)
        t = config.training

        def update(agent=agent, replay=replay, t=t, rng=rng) -> None:
            agent.update(replay.sample(t.batch, t.length, rng), rng)
            if args.device.startswith("cuda"):
                torch.cuda.synchronize()

        seconds = _median_seconds(update, args.repeats if name != "paper" else 2)
        starts = config.actor_critic.start_states or t.batch * t.length
        print(
            f"{name:>6}: update {seconds:6.2f} s = {1 / seconds:6.2f} updates/s  "
            f"(B={t.batch}, L={t.length}, H={config.actor_critic.horizon}, {starts} starts)"
        )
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
        print(f"acting at batch 1 ({label}): {ms:.2f} ms{target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
