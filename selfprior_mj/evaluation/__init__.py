"""Evaluation: trained agents as dm_env policies, reaching and removal metrics."""

from selfprior_mj.evaluation.evaluate import Agent, evaluate_policy, load_agent

__all__ = ["Agent", "evaluate_policy", "load_agent"]
