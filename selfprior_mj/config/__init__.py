"""Configuration of the deep agent: one frozen dataclass per component, nested in :class:`Config`.

- :mod:`~selfprior_mj.config.schema`: the dataclasses, with a ``Literal`` type for every field
  that takes one of a fixed set of values, checked when a config is built.
- :mod:`~selfprior_mj.config.presets`: :func:`paper` (Table 3), :func:`cpu` (the default),
  :func:`arm5` (the 5-joint arm), :func:`infant` (the whole infant), :func:`debug` and
  :func:`privileged`, by name in
  :data:`PRESETS`.
- :mod:`~selfprior_mj.config.overrides`: ``section.field=value`` overrides
  (:func:`apply_overrides`) and the checks across fields (:func:`validate`).

>>> from selfprior_mj import config as configs
>>> configs.apply_overrides(configs.cpu(), ["training.episodes=200"]).training.episodes
200
"""

from __future__ import annotations

import typing

from selfprior_mj.config.overrides import apply_overrides, validate
from selfprior_mj.config.presets import (
    PRESETS,
    arm5,
    cpu,
    debug,
    infant,
    paper,
    preset,
    privileged,
)
from selfprior_mj.config.schema import (
    ActorCriticConfig,
    ActorGradient,
    ActorInputs,
    Config,
    EFEConfig,
    EncoderConfig,
    FreeNatsOver,
    Modalities,
    RSSMConfig,
    SelfPriorConfig,
    SelfPriorEpisodes,
    TrainingConfig,
    choices,
)

MODALITIES: tuple[str, ...] = typing.get_args(Modalities)
"""What a self-prior can see (``SelfPriorConfig.modalities``)."""
FREE_NATS_OVER: tuple[str, ...] = typing.get_args(FreeNatsOver)
"""Where the free nats clamp the KL (``RSSMConfig.free_nats_over``)."""

__all__ = [
    "FREE_NATS_OVER",
    "MODALITIES",
    "PRESETS",
    "ActorCriticConfig",
    "ActorGradient",
    "ActorInputs",
    "Config",
    "EFEConfig",
    "EncoderConfig",
    "FreeNatsOver",
    "Modalities",
    "RSSMConfig",
    "SelfPriorConfig",
    "SelfPriorEpisodes",
    "TrainingConfig",
    "apply_overrides",
    "arm5",
    "choices",
    "cpu",
    "debug",
    "infant",
    "paper",
    "preset",
    "privileged",
    "validate",
]
