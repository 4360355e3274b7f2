"""Evaluation: the reaching protocol of the paper's continuous experiment (§4.2, Fig. 8), with
its controls, intervals and figures.

- :mod:`~selfprior_mj.evaluation.episode`: one episode, step by step (:class:`EpisodeTrace`);
- :mod:`~selfprior_mj.evaluation.protocol`: the metrics of an episode, their aggregates with
  intervals, and the protocol over agents and controls (the one way an episode is scored);
- :mod:`~selfprior_mj.evaluation.figures` and :mod:`~selfprior_mj.evaluation.report`: Fig. 8a/8b
  and the files of an evaluation.
"""

from selfprior_mj.evaluation.episode import EpisodeTrace, evaluation_env, run_episode
from selfprior_mj.evaluation.protocol import (
    ProtocolConfig,
    ProtocolResult,
    aggregate,
    episode_metrics,
    evaluate_runs,
    headline,
    run_protocol,
    score,
)
from selfprior_mj.evaluation.report import table, write_outputs

__all__ = [
    "EpisodeTrace",
    "ProtocolConfig",
    "ProtocolResult",
    "aggregate",
    "episode_metrics",
    "evaluate_runs",
    "evaluation_env",
    "headline",
    "run_episode",
    "run_protocol",
    "score",
    "table",
    "write_outputs",
]
