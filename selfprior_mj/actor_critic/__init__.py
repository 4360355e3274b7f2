"""Policy q(a|s) and utility g(s), trained on lambda-returns of expected free energy."""

from selfprior_mj.actor_critic.networks import Actor, Utility, lambda_returns

__all__ = ["Actor", "Utility", "lambda_returns"]
