"""What the evaluate and grid commands share: thread and protocol options, and the lines that
print a policy's aggregate with its intervals."""

from __future__ import annotations

import argparse

__all__ = ["add_protocol_arguments", "add_threads", "protocol_config", "protocol_line", "say"]


def add_threads(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads for the agent (default 1: acting one step at a time is fastest so)",
    )


def add_protocol_arguments(parser: argparse.ArgumentParser) -> None:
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


def protocol_config(args: argparse.Namespace, seeds: int, flag: str, **extra):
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


def say(line: str) -> None:
    print(line, flush=True)


def _interval(stat: dict, scale: float = 1.0, unit: str = "") -> str:
    if stat.get("mean", stat.get("rate")) is None:
        return "n/a"
    value = stat.get("rate", stat.get("mean"))
    low, high = stat["ci"]
    return f"{scale * value:.1f}{unit} [{scale * low:.1f}, {scale * high:.1f}]"


def protocol_line(policy: str, s: dict) -> str:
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
        if s.get("near_reversals", {}).get("n"):
            line += f" ({_interval(s['near_reversals'], 100, '%')} near the sticker)"
        if s.get("returns_next_step", {}).get("n"):
            r = s["returns_next_step"]
            line += f"; back in reach a step after {r['k']} of {r['n']} exits from it"
    if s["efe_before_attach"]["n"]:
        line += (
            f"\n          EFE before {_interval(s['efe_before_attach'])}, sticker on "
            f"{_interval(s['efe_while_attached'])}, after removal "
            f"{_interval(s['efe_after_removal'])}"
        )
    return line
