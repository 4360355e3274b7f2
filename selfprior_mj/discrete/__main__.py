"""``python -m selfprior_mj.discrete --seed 0 --out DIR``: the whole discrete experiment.

Runs the paper's protocol (§4.1), measures reach rate and dwell fraction in every probe
condition against a random policy, and writes ``trace.npz``, ``metrics.json`` and the figures
(``fig4_self_prior.png``, ``fig5a_before.png``, ``fig5b_after.png``, ``fig6_adapted.png``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from selfprior_mj.discrete.experiment import ProtocolConfig, config_dict, run_protocol
from selfprior_mj.discrete.figures import plot_behaviour, plot_self_prior
from selfprior_mj.provenance import run_record
from selfprior_mj.serialise import write_json, write_npz


def _positive(value: str) -> int:
    number = int(value)
    if number < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return number


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m selfprior_mj.discrete", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the whole run")
    parser.add_argument("--out", type=Path, default=Path("runs/discrete"), help="output folder")
    parser.add_argument("--babbling-steps", type=_positive, default=10_000)
    parser.add_argument("--adaptation-steps", type=_positive, default=20_000)
    parser.add_argument("--trials-per-start", type=_positive, default=25)
    parser.add_argument("--horizon", type=_positive, default=4)
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    args = parser.parse_args(argv)

    config = ProtocolConfig(
        babbling_steps=args.babbling_steps,
        adaptation_steps=args.adaptation_steps,
        trials_per_start=args.trials_per_start,
        horizon=args.horizon,
    )
    record = run_record()
    start = time.perf_counter()
    trace, probes = run_protocol(config, seed=args.seed, progress=True)
    elapsed = time.perf_counter() - start

    args.out.mkdir(parents=True, exist_ok=True)
    write_npz(args.out / "trace.npz", trace)
    metrics = {
        "probes": [dataclasses.asdict(p) for p in probes],
        "seed": args.seed,
        "config": config_dict(config),
        "run": record,
        "seconds": round(elapsed, 2),
    }
    write_json(args.out / "metrics.json", metrics)
    figures = []
    if not args.no_figures:
        world = config.world
        figures = [
            plot_self_prior(trace, world, args.out / "fig4_self_prior.png"),
            plot_behaviour(
                trace,
                world,
                "t0_probe",
                "Before acquiring the self-prior (t = 0)",
                args.out / "fig5a_before.png",
            ),
            plot_behaviour(
                trace,
                world,
                "reaching_probe",
                f"After acquiring the self-prior (t = {config.babbling_steps:,})",
                args.out / "fig5b_after.png",
            ),
            plot_behaviour(
                trace,
                world,
                "adapted_probe",
                f"Sticker long at {config.adaptation_sticker} "
                f"(t = {config.babbling_steps + config.adaptation_steps:,})",
                args.out / "fig6_adapted.png",
            ),
        ]

    print(
        f"\n{'after steps':>11} {'sticker':>7} | {'reach':>6} {'dwell':>6} | "
        f"{'random reach':>12} {'random dwell':>12}"
    )
    for p in probes:
        print(
            f"{p.after_steps:>11,} {p.sticker:>7} | {p.reach_rate:>6.2f} {p.dwell_fraction:>6.2f} | "
            f"{p.random_reach_rate:>12.2f} {p.random_dwell_fraction:>12.2f}"
        )
    print(
        f"\n({probes[0].trials} trials per condition; reach = on the sticker within "
        f"{config.reach_within} steps, dwell = fraction of {config.trial_steps} steps on it)"
    )
    print(f"protocol and probes: {elapsed:.1f} s")
    for path in [args.out / "trace.npz", args.out / "metrics.json", *figures]:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
