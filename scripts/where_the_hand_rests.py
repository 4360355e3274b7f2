#!/usr/bin/env python
"""Where a preset's babbling hand rests, and how its training babbler scores, before training:
``python scripts/where_the_hand_rests.py --preset arm5 [--set training.babbling_bias=...]``.

The check of ``docs/bodies.md``, step 8, for a new body or a new babbling bias: over the
tactile grid the babbling hand should touch (be within the tactile range) in nearly every frame
(:func:`selfprior_mj.probes.babbling.where_the_hand_rests`). It also runs the training babbler
through the reaching protocol on the development evaluation seeds (the fair control a trained
agent is compared with).
"""

from __future__ import annotations

import argparse

from selfprior_mj.config import PRESETS, apply_overrides, preset
from selfprior_mj.evaluation.protocol import ProtocolConfig, headline, score
from selfprior_mj.policy.baselines import babbler_policy
from selfprior_mj.probes.babbling import where_the_hand_rests


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", choices=sorted(PRESETS), default="cpu")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    parser.add_argument("--seeds", type=int, default=8, help="babbling episodes (seeds 0..N-1)")
    parser.add_argument(
        "--eval-seeds", type=int, default=16, help="development evaluation seeds 0..N-1 (0: skip)"
    )
    args = parser.parse_args()
    training = apply_overrides(preset(args.preset), args.set).training
    print(f"{training.task}, babbling bias {tuple(training.babbling_bias)}")
    print(where_the_hand_rests(training, range(args.seeds)).describe(), flush=True)
    if args.eval_seeds:
        config = ProtocolConfig(task=training.task, seeds=tuple(range(args.eval_seeds)))
        figures = headline(score(babbler_policy(training), config))
        print(
            "training babbler:",
            ", ".join(f"{k} {v:.3g}" for k, v in figures.items() if v is not None),
        )


if __name__ == "__main__":
    main()
