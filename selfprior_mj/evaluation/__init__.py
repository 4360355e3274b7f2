"""Evaluation: trained agents as dm_env policies, reaching and removal metrics, and the reaching
protocol of the paper's Fig. 8 (§4.2) with its figures."""

from selfprior_mj.evaluation.evaluate import Agent, evaluate_policy, load_agent
from selfprior_mj.evaluation.protocol import (
    ProtocolConfig,
    evaluate_runs,
    run_protocol,
    write_outputs,
)

__all__ = [
    "Agent",
    "ProtocolConfig",
    "evaluate_policy",
    "evaluate_runs",
    "load_agent",
    "run_protocol",
    "write_outputs",
]
