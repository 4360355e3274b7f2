"""What a seed grid is: M model seeds x N env seeds, one training configuration, one protocol.

The paper's Fig. 8b pools 64 experiments = 8 model seeds x 8 env seeds: 8 agents trained with
different seeds, each evaluated on the same 8 evaluation episodes of the Fig. 8 protocol
(:mod:`selfprior_mj.evaluation.protocol`). A :class:`GridSpec` says which: the preset and the
overrides every trial trains with, the model seeds (one trial each), the protocol whose seeds are
the env seeds, and the folder the grid lives in. It is the one object every trial receives, so it
is frozen and picklable, and it fails on a bad preset or override before anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from selfprior_mj import config as configs
from selfprior_mj.evaluation.protocol import ProtocolConfig

__all__ = ["EPISODE_SETTINGS", "GridSpec", "parse_seeds"]

EPISODE_SETTINGS = (
    "task",
    "seeds",
    "attach_step",
    "episode_length",
    "reach_window",
    "deterministic",
    "record_tactile",
)
"""The protocol settings that change the evaluation episodes; the others (intervals, the random
baseline) only change the pooled report, so a trial's evaluation stays current across them."""


def parse_seeds(text: str) -> tuple[int, ...]:
    """Model seeds from ``"0-7"``, ``"3"``, ``"0,2,5-6"`` (ranges inclusive, in order given).

    Example:
        >>> parse_seeds("0-3,7")
        (0, 1, 2, 3, 7)
    """
    seeds: list[int] = []
    for part in text.replace(" ", "").split(","):
        if not part:
            continue
        low, dash, high = part.partition("-")
        try:
            first, last = int(low), int(high if dash else low)
        except ValueError:
            raise ValueError(
                f"bad seed list {text!r}: use numbers and ranges, e.g. 0-7 or 0,2,5-6"
            ) from None
        if last < first:
            raise ValueError(f"bad seed range {part!r}: {last} < {first}")
        seeds.extend(range(first, last + 1))
    if not seeds:
        raise ValueError(f"no seeds in {text!r}")
    if len(set(seeds)) < len(seeds):
        raise ValueError(f"seed list {text!r} names a seed twice")
    return tuple(seeds)


@dataclass(frozen=True)
class GridSpec:
    """What a grid trains and how it evaluates (picklable: it travels to every trial).

    Arguments:
        out: The grid's folder (see :mod:`selfprior_mj.sweep.store`); made absolute.
        preset: Training preset (:data:`selfprior_mj.config.PRESETS`).
        overrides: ``section.field=value`` overrides (:func:`selfprior_mj.config.apply_overrides`).
        model_seeds: Training seeds, one trial each (the paper: 8).
        protocol: The Fig. 8 protocol; its ``seeds`` are the env seeds every trial is evaluated
            on (the paper: 8), ``baselines`` adds the random policy and the training babbler to
            the pooled report, ``phantom`` each trial's phantom-sticker control.
    """

    out: Path
    preset: str = "cpu"
    overrides: tuple[str, ...] = ()
    model_seeds: tuple[int, ...] = tuple(range(8))
    protocol: ProtocolConfig = field(default_factory=lambda: ProtocolConfig(seeds=range(8)))

    def __post_init__(self) -> None:
        object.__setattr__(self, "out", Path(self.out).absolute())
        object.__setattr__(self, "overrides", tuple(self.overrides))
        object.__setattr__(self, "model_seeds", tuple(int(s) for s in self.model_seeds))
        if not self.model_seeds:
            raise ValueError("a grid needs at least one model seed")
        if len(set(self.model_seeds)) < len(self.model_seeds):
            raise ValueError(f"model seeds repeat: {self.model_seeds}")
        if min(self.model_seeds) < 0:
            raise ValueError(f"model seeds must not be negative: {self.model_seeds}")
        self.config()  # unknown presets and bad overrides fail here, before anything runs

    def config(self) -> configs.Config:
        """The resolved training configuration of every trial."""
        return configs.apply_overrides(configs.preset(self.preset), list(self.overrides))

    @property
    def env_seeds(self) -> tuple[int, ...]:
        """The evaluation seeds ``k`` (environment seed ``EVAL_SEED_BASE + k``)."""
        return self.protocol.seeds

    @property
    def experiments(self) -> int:
        """Model seeds x env seeds (the paper's Fig. 8b: 8 x 8 = 64)."""
        return len(self.model_seeds) * len(self.env_seeds)

    def run_dir(self, seed: int) -> Path:
        """The run directory of model seed ``seed``."""
        return self.out / "runs" / f"{self.preset}-seed{seed}"
