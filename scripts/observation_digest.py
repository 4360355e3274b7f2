#!/usr/bin/env python
"""One SHA-256 digest of every observation of seeded babbling episodes on the given tasks:
``python scripts/observation_digest.py [--tasks sticker_reach sticker_reach_arm5]``.

A refactor of a body, its skin or its task must leave what the agent observes bit-identical:
run this at the commit before and after it (each checkout with its own install) and compare
the two digests. The episodes are uniform random actions, seeded, with the task's default
sticker schedule, so the digest covers free motion, touches, the sticker and its removal. Floats
are hashed as their bytes, so the comparison holds on one machine and one MuJoCo version.
"""

from __future__ import annotations

import argparse
import hashlib

import numpy as np

from selfprior_mj import tasks


def digest(task_names: list[str], seeds: int, steps: int) -> tuple[str, int]:
    """The digest of ``seeds`` episodes of ``steps`` steps per task, and the frames hashed."""
    h, frames = hashlib.sha256(), 0
    for task in task_names:
        for seed in range(seeds):
            env = tasks.load(task, seed=seed, episode_length=steps)
            rng = np.random.default_rng(seed)
            timestep = env.reset()
            while True:
                for key in sorted(timestep.observation):
                    h.update(key.encode())
                    h.update(np.ascontiguousarray(timestep.observation[key]).tobytes())
                frames += 1
                if timestep.last():
                    break
                timestep = env.step(rng.uniform(-1, 1, env.action_spec().shape))
    return h.hexdigest(), frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--tasks", nargs="+", default=["sticker_reach", "sticker_reach_arm5"], choices=tasks.SUITE
    )
    parser.add_argument("--seeds", type=int, default=4, help="episodes per task (seeds 0..N-1)")
    parser.add_argument("--steps", type=int, default=600, help="steps per episode")
    args = parser.parse_args()
    value, frames = digest(args.tasks, args.seeds, args.steps)
    print(f"{value}  ({frames} frames of {', '.join(args.tasks)})")


if __name__ == "__main__":
    main()
