"""Speed of the discrete experiment: one planning step, and the whole protocol with its probes.

A planning step is what the agent does every step it plans: the posterior (Eq. 9), the expected
free energy of all 81 policies (Eq. 11) and sampling a policy (Eq. 12). It is timed on the
states the agent actually meets (a sticker appearing after babbling), as the median of
``--repeats`` blocks. The whole protocol (30,120 steps, 9 probe conditions x 100 trials x 2
policies) is timed end to end, median of ``--protocol-repeats`` runs.

    python benchmarks/discrete_speed.py

Issue 3's targets: a planning step <= 0.2 ms, the whole protocol <= 30 s. For scale, pymdp (JAX)
needs ~4 ms per planning step for a model of this size (measured on this machine, see
shared/notes/field-notes.md).
"""

from __future__ import annotations

import argparse
import statistics
import time

from selfprior_mj.discrete import DiscreteAgent, DiscreteEnvironment, DiscreteWorld
from selfprior_mj.discrete.experiment import ProtocolConfig, run_protocol


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="planning steps per block")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--protocol-repeats", type=int, default=3)
    args = parser.parse_args()

    world = DiscreteWorld()
    agent, env = DiscreteAgent(world, seed=0), DiscreteEnvironment(world, hand=2)
    for _ in range(10_000):
        env.step(agent.babble(env.observe()))
    agent.learn = False
    blocks = []
    for block in range(args.repeats):
        env.place_sticker((1, 2, 3)[block % 3])
        env.place_hand(4)
        agent.reset()
        start = time.perf_counter()
        for _ in range(args.steps):
            env.step(agent.act(env.observe())[0])
        blocks.append((time.perf_counter() - start) / args.steps)
    step = statistics.median(blocks)

    runs = []
    for seed in range(args.protocol_repeats):
        start = time.perf_counter()
        trace, probes = run_protocol(ProtocolConfig(), seed=seed)
        runs.append(time.perf_counter() - start)
    protocol = statistics.median(runs)

    print(
        f"planning step (posterior + 81-policy EFE + sample): {1e3 * step:.3f} ms median "
        f"of {args.repeats} x {args.steps}  [target <= 0.2 ms; pymdp ~4 ms]"
    )
    print(
        f"whole protocol ({len(trace['hand']):,} steps) and {len(probes)} probe conditions "
        f"x {probes[0].trials} trials: {protocol:.2f} s median of {args.protocol_repeats}  "
        f"[target <= 30 s]"
    )
    ok = step <= 0.2e-3 and protocol <= 30
    print("meets both targets" if ok else "MISSES a target")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
