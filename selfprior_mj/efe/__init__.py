"""Expected free energy (Eq. 6): named, weighted terms evaluated on imagined states."""

from selfprior_mj.efe.terms import ExpectedFreeEnergy, PreferredPrior

__all__ = ["ExpectedFreeEnergy", "PreferredPrior"]
