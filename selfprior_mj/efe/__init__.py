"""Expected free energy (Eq. 6): named, weighted terms evaluated on imagined states, and the
learned costs that may add one (the privileged distance: pipeline validation only)."""

from selfprior_mj.efe.privileged import PrivilegedDistance, learned_cost_for
from selfprior_mj.efe.terms import ExpectedFreeEnergy, LearnedCost, PreferredPrior

__all__ = [
    "ExpectedFreeEnergy",
    "LearnedCost",
    "PreferredPrior",
    "PrivilegedDistance",
    "learned_cost_for",
]
