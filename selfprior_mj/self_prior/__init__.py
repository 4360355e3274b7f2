"""The self-prior: a density model of the agent's own (embedded) observations."""

from selfprior_mj.self_prior.flow import SelfPrior

__all__ = ["SelfPrior"]
