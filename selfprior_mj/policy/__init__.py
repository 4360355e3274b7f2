"""Policies of the task: a trained agent (:class:`Agent`, :func:`load_agent`) and the controls
it is compared with (unbiased random actions, the training babbler).

A ``make_policy(env, k) -> (time_step -> action)`` factory builds the policy of evaluation seed
``k``; the evaluation protocol (:mod:`selfprior_mj.evaluation`) takes them.
"""

from selfprior_mj.policy.agent import Agent, agent_policy, load_agent
from selfprior_mj.policy.baselines import babbler_policy, random_policy

__all__ = ["Agent", "agent_policy", "babbler_policy", "load_agent", "random_policy"]
