"""Environment speed: dm_env steps per second including touch, against a bare mj_step.

Both are measured in the same run, single-threaded, on the same model: the bare loop calls
``mujoco.mj_step`` on the task's own MjModel/MjData; the environment loop calls ``env.step``
(action handling, workspace rule, kinematics, sticker bookkeeping, the tactile frame, the
observation dict) with a sticker attached, twice: driven by pre-drawn uniform babbling actions
(the policy's cost is not counted), and in the costliest case, the hand resting on the sticker
so that both disks are drawn every step. Each figure is the median of ``--repeats`` timed
blocks.

    python benchmarks/env_speed.py [--task sticker_reach] [--steps 20000] [--repeats 7]

Targets (:data:`TARGETS`): >= 20,000 env steps/s on the project's 2-core CPU machine for the
one-armed bodies, >= 10,000 for the whole infant (10 joints, five patches); peer infant touch
environments: ~456 steps/s. The cost per 1,000 taxels compares skins of different sizes.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import statistics
import time

import numpy as np

from selfprior_mj import tasks  # imports mujoco after choosing MUJOCO_GL

TARGETS = {"sticker_reach_infant": 10_000}
"""Steps per second a task must reach (default :data:`TARGET`)."""
TARGET = 20_000


def _median_rate(block: callable, steps: int, repeats: int) -> float:
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        block()
        rates.append(steps / (time.perf_counter() - start))
    return statistics.median(rates)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="sticker_reach", choices=sorted(tasks.SUITE))
    parser.add_argument("--steps", type=int, default=20_000, help="steps per timed block")
    parser.add_argument("--repeats", type=int, default=7, help="timed blocks (median reported)")
    args = parser.parse_args()

    import mujoco

    env = tasks.load(args.task, seed=0, attach_step=0, episode_length=10**9)
    env.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (args.steps, *env.action_spec().shape))
    model, data = env.physics.model.ptr, env.physics.data.ptr

    def bare() -> None:
        for _ in range(args.steps):
            mujoco.mj_step(model, data)

    def babbling() -> None:
        step = env.step
        for action in actions:
            step(action)

    resting = tasks.load(
        args.task, seed=0, attach_step=0, episode_length=10**9, removal_steps=10**9
    )
    resting.reset()
    radius = resting.physics.sticker_radius
    rng = np.random.default_rng(1)
    found = None
    for _ in range(10**6):  # babble until a hand presses the skin, then put the sticker there
        for patch, (u, v, w) in resting.physics.hands_on_skin():
            if w <= 0.001 and patch.grid.contains(u, v, margin=radius):
                found = patch.name, u, v
                break
        if found:
            break
        resting.step(rng.uniform(-1, 1, resting.action_spec().shape))
    resting.task.attach_sticker(resting.physics, position=found[1:], patch=found[0])
    still = np.zeros(resting.action_spec().shape)

    def on_sticker() -> None:
        step = resting.step
        for _ in range(args.steps):
            step(still)

    babbling()  # warm-up
    env_rate = _median_rate(babbling, args.steps, args.repeats)
    worst_rate = _median_rate(on_sticker, args.steps, args.repeats)
    bare_rate = _median_rate(bare, args.steps, args.repeats)
    observation = resting.task.get_observation(resting.physics)
    patches = env.physics.patches
    lit = sum(int((observation[patch.name] > 0).sum()) for patch in patches)
    taxels = sum(int(np.prod(patch.grid.shape)) for patch in patches)
    target = TARGETS.get(args.task, TARGET)

    print(
        f"task {args.task}: {len(env.physics.controlled_joints)} controlled joints, "
        f"{len(env.physics.hands)} hand(s), {len(patches)} patch(es) of {taxels} taxels; "
        f"median of {args.repeats} x {args.steps} steps, single thread"
    )
    print(f"  bare mj_step         {bare_rate:>10,.0f} steps/s  ({1e6 / bare_rate:6.1f} us/step)")
    print(f"  env.step, babbling   {env_rate:>10,.0f} steps/s  ({1e6 / env_rate:6.1f} us/step)")
    print(
        f"  env.step, on sticker {worst_rate:>10,.0f} steps/s  ({1e6 / worst_rate:6.1f} us/step)"
        f"  [{lit} taxels lit]"
    )
    print(
        f"  ratio env.step / mj_step = {env_rate / bare_rate:.3f} babbling, "
        f"{worst_rate / bare_rate:.3f} on the sticker"
    )
    print(
        f"  per 1,000 taxels: {1e9 / env_rate / taxels:.1f} us/step babbling, "
        f"{1e9 / worst_rate / taxels:.1f} on the sticker"
    )
    slowest = min(env_rate, worst_rate)
    verdict = "meets" if slowest >= target else "MISSES"
    print(
        f"  target >= {target:,} env steps/s: {verdict} it ({slowest / target:.2f}x, slowest case)"
    )
    return 0 if slowest >= target else 1


if __name__ == "__main__":
    raise SystemExit(main())
