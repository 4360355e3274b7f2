"""Seed grids and sweeps: M model seeds x N env seeds (the paper's Fig. 8b: 8 x 8 = 64
experiments), in parallel on this machine's cores or on Ray, pooled into one Fig. 8 report."""

from selfprior_mj.sweep.backends import (
    Backend,
    BackendUnavailable,
    LocalBackend,
    Lost,
    RayBackend,
    make_backend,
)
from selfprior_mj.sweep.grid import GridResult, run_grid
from selfprior_mj.sweep.spec import GridSpec, parse_seeds
from selfprior_mj.sweep.store import GridBusy
from selfprior_mj.sweep.trial import TrialResult, run_trial, trial_finished

__all__ = [
    "Backend",
    "BackendUnavailable",
    "GridBusy",
    "GridResult",
    "GridSpec",
    "LocalBackend",
    "Lost",
    "RayBackend",
    "TrialResult",
    "make_backend",
    "parse_seeds",
    "run_grid",
    "run_trial",
    "trial_finished",
]
