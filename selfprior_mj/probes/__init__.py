"""Research probes: what a trained model and its self-prior say about the frames, reaches and
places that decide whether reaching emerges (§4.2's analysis), and tools that take the actor out
of the loop. None of this reaches training; the training core never imports it.

- :mod:`~selfprior_mj.probes.diagnostics`: the self-prior by frame type and by distance, the
  sticker the world model draws and keeps in imagination, EFE along scripted reaches;
- :mod:`~selfprior_mj.probes.scripted`: scripted reachers that read the true state;
- :mod:`~selfprior_mj.probes.planning`: model-predictive control on the learned model;
- :mod:`~selfprior_mj.probes.offline`: the actor and utility trained alone on frozen models;
- :mod:`~selfprior_mj.probes.babbling`: where a body's babbling hand rests, before any training.

:func:`periodic` and :func:`final` are the one hook by which a training run asks for them
(``selfprior-mj train --probes``): the first during training, beside each periodic evaluation,
the second once at the end (``probes.json``); :func:`describe` prints the second.
"""

from __future__ import annotations

from collections.abc import Sequence

from selfprior_mj.config import Config
from selfprior_mj.probes.diagnostics import (
    decoded_sticker,
    efe_of_scripted_reach,
    self_prior_by_distance,
    self_prior_by_frame_type,
    sticker_in_imagination,
)
from selfprior_mj.training.agent import SelfPriorAgent

__all__ = ["describe", "final", "periodic"]


def _bias(config: Config) -> tuple[float, ...] | None:
    return config.training.babbling_bias or None


def _frame_types(agent: SelfPriorAgent, config: Config, seeds: Sequence[int]) -> dict:
    if config.efe.self_prior <= 0:
        return {}
    result = self_prior_by_frame_type(
        agent, config.training.task, seeds, babbling_bias=_bias(config)
    )
    return {f"self_prior/{name}": value["log_prob"] for name, value in result.items()}


def _decoded_sticker(agent: SelfPriorAgent, config: Config) -> dict:
    result = decoded_sticker(agent, config.training.task, babbling_bias=_bias(config))
    return {"world_model/decoded_sticker": result["intensity"]}


def periodic(agent: SelfPriorAgent, config: Config, seeds: Sequence[int]) -> dict[str, float]:
    """Scalars for a periodic evaluation: the self-prior's log-density by frame type
    (``self_prior/<type>``), the decoded touch on a visible sticker
    (``world_model/decoded_sticker``: 1 drawn, 0 ignored), the EFE along scripted reaches
    (``scripted_reach_<travel>/*``) and the sticker kept in imagination
    (``world_model/sticker_in_imagination/*``)."""
    task = config.training.task
    out = _frame_types(agent, config, seeds) | _decoded_sticker(agent, config)
    for travel in ("lifted", "skin"):
        result = efe_of_scripted_reach(agent, task, seeds, travel=travel)
        out |= {f"scripted_reach_{travel}/{k}": v for k, v in result.items() if k != "episodes"}
    result = sticker_in_imagination(agent, task, seeds)
    return out | {f"world_model/sticker_in_imagination/{k}": v for k, v in result.items()}


def final(agent: SelfPriorAgent, config: Config, seeds: Sequence[int]) -> dict:
    """The probes once, at the end of a run (``probes.json``)."""
    task = config.training.task
    few = list(seeds)[:8]
    return {
        "self_prior_by_frame_type": _frame_types(agent, config, seeds),
        **_decoded_sticker(agent, config),
        "efe_of_scripted_reach": {
            travel: efe_of_scripted_reach(agent, task, few, travel=travel)
            for travel in ("lifted", "skin")
        },
        "self_prior_by_distance": (
            self_prior_by_distance(agent, task, few) if config.efe.self_prior > 0 else {}
        ),
        "sticker_in_imagination": sticker_in_imagination(agent, task, few),
    }


def describe(report: dict) -> str:
    """The lines a person reads of :func:`final`'s report."""
    lines = [
        f"  {name:<36} {value:8.1f} nats"
        for name, value in report["self_prior_by_frame_type"].items()
    ]
    lines.append(
        f"  world model's decoded touch on a visible sticker: "
        f"{report['world_model/decoded_sticker']:.2f} (truth 1; ~0: it ignores the sticker)"
    )
    for travel, scripted in report["efe_of_scripted_reach"].items():
        lines.append(
            f"  EFE along a scripted reach ({travel}): before {{before:.1f}}, attached "
            "{attached:.1f}, after removal {after:.1f} (never stickered "
            "{after_never_attached:.1f}); reaching pays in imagination in {pays:.0%} of "
            "episodes".format(**scripted, pays=scripted["reach_pays"])
        )
    by_distance = report["self_prior_by_distance"]
    if by_distance:
        lines.append(
            "  hand held on the skin d mm from the sticker: self-prior log p / actor's approach"
            " / what removal would add to log p"
        )
        lines.append(
            "    "
            + "  ".join(
                f"{d:.0f} mm: {p:+.1f} / {a:+.1f} mm / {g:+.1f}"
                for d, p, a, g in zip(
                    by_distance["distances_mm"],
                    by_distance["log_prob"],
                    by_distance["approach_mm"],
                    by_distance["removal_gain"],
                    strict=True,
                )
            )
        )
    lines.append(
        "  the sticker 20 mm from the pressed hand, decoded (truth 1): posterior {posterior:.2f}, "
        "after 15 imagined steps of keeping still {still:.2f}, of moving away {moved:.2f}".format(
            **report["sticker_in_imagination"]
        )
    )
    return "\n".join(lines)
