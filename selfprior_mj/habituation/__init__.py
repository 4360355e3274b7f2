"""Habituation in the continuous world (beyond the paper, its §5): a self-prior that learns in
temporal order while the agent acts (:mod:`~selfprior_mj.habituation.learner`), the protocol
that keeps a sticker at one place and then moves it (:mod:`~selfprior_mj.habituation.protocol`,
the continuous analogue of §4.1's adaptation phase) and its figures
(:mod:`~selfprior_mj.habituation.figures`)."""

from selfprior_mj.habituation.learner import HabituatingAgent, OnlineSelfPrior, OnlineSettings
from selfprior_mj.habituation.protocol import (
    HabituationConfig,
    attachments,
    default_places,
    habituation_time,
    load_replay,
    run_habituation,
)

__all__ = [
    "HabituatingAgent",
    "HabituationConfig",
    "OnlineSelfPrior",
    "OnlineSettings",
    "attachments",
    "default_places",
    "habituation_time",
    "load_replay",
    "run_habituation",
]
