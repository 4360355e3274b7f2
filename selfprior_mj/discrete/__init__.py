"""The discrete self-prior experiment (§3.1, §4.1, Appendix A.1): categorical active inference."""

from selfprior_mj.discrete.agent import (
    DiscreteAgent,
    SelfPrior,
    enumerate_policies,
    expected_free_energy,
    policy_distribution,
    posterior,
)
from selfprior_mj.discrete.model import ACTIONS, DiscreteEnvironment, DiscreteWorld

__all__ = [
    "ACTIONS",
    "DiscreteAgent",
    "DiscreteEnvironment",
    "DiscreteWorld",
    "SelfPrior",
    "enumerate_policies",
    "expected_free_energy",
    "policy_distribution",
    "posterior",
]
