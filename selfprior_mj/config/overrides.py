"""Command-line overrides, ``section.field=value`` (``training.episodes=200``,
``efe.information_gain=0.1``), and :func:`validate`, the checks across fields.

>>> from selfprior_mj.config.presets import debug
>>> config = apply_overrides(debug(), ["training.episodes=8", "actor_critic.inputs=stochastic"])
>>> config.training.episodes, config.actor_critic.inputs
(8, 'stochastic')
"""

from __future__ import annotations

import dataclasses
from typing import Any

from selfprior_mj.config.schema import Config

__all__ = ["apply_overrides", "validate"]


def _parse(text: str, default: Any) -> Any:
    """``text`` as a value of the type of ``default`` (a ``Literal`` field's choices are checked
    when its section is rebuilt)."""
    if isinstance(default, bool):
        if text.lower() in ("true", "1", "yes", "on"):
            return True
        if text.lower() in ("false", "0", "no", "off"):
            return False
        raise ValueError(f"expected true or false, got {text!r}")
    if isinstance(default, int):
        return int(text)
    if isinstance(default, float):
        return float(text)
    if isinstance(default, tuple):
        # "0,0,-0.3", "(0, 0, -0.3)" and "[0, 0, -0.3]" all name the same tuple
        items = [item for item in text.strip("()[] ").split(",") if item.strip()]
        kind = type(default[0]) if default else float  # the empty tuples are all numbers
        return tuple(kind(item.strip()) for item in items)
    return text


def apply_overrides(config: Config, overrides: list[str]) -> Config:
    """Applies ``section.field=value`` overrides; raises ``ValueError`` naming what is valid.

    Each override rebuilds its section, which checks a ``Literal`` field's choices at once; the
    checks across fields (:func:`validate`) run once all overrides are in, so that their order
    does not matter.
    """
    for override in overrides:
        if "=" not in override:
            raise ValueError(f"override {override!r} must look like section.field=value")
        path, text = override.split("=", 1)
        if "." not in path:
            raise ValueError(
                f"override {override!r} must name a section, e.g. training.episodes=10"
            )
        section_name, key = path.split(".", 1)
        sections = [f.name for f in dataclasses.fields(config) if f.name != "preset"]
        if section_name not in sections:
            raise ValueError(f"unknown section {section_name!r}; sections: {sections}")
        section = getattr(config, section_name)
        keys = [f.name for f in dataclasses.fields(section)]
        if key not in keys:
            raise ValueError(f"unknown field {section_name}.{key}; fields: {keys}")
        try:
            value = _parse(text, getattr(section, key))
        except ValueError as err:
            raise ValueError(f"bad value for {path}: {err}") from None
        config = dataclasses.replace(
            config, **{section_name: dataclasses.replace(section, **{key: value})}
        )
    validate(config)
    return config


def validate(config: Config) -> None:
    """Raises ``ValueError`` for values no run can use: ranges and checks across fields.

    A ``Literal`` field's choices are checked when its section is built (``__post_init__``), so
    no config holds a value outside them; this checks what one field alone cannot. It is not
    run when a :class:`Config` is built, so that a config may pass through invalid states on
    the way (one override at a time); :func:`apply_overrides` and the training loop call it.
    """
    t, ac = config.training, config.actor_critic
    checks = [
        (t.episode_length >= t.length, "training.length must not exceed training.episode_length"),
        (t.episodes >= t.initial_episodes >= 1, "need episodes >= initial_episodes >= 1"),
        (0 <= t.policy_fraction <= 1, "training.policy_fraction must lie in [0, 1]"),
        (0 <= t.sticker_fraction <= 1, "training.sticker_fraction must lie in [0, 1]"),
        (t.envs >= 1 and t.batch >= 1 and t.length >= 2, "envs, batch >= 1 and length >= 2"),
        (ac.updates >= 1, "actor_critic.updates must be >= 1"),
        (0 < ac.discount <= 1 and 0 <= ac.lambda_ <= 1, "discount in (0, 1], lambda_ in [0, 1]"),
        (0 <= config.self_prior.sticker_fraction <= 1, "self_prior.sticker_fraction in [0, 1]"),
        (0 <= config.rssm.kl_balance <= 1, "rssm.kl_balance must lie in [0, 1]"),
    ]
    for ok, message in checks:
        if not ok:
            raise ValueError(message)
