"""Environment seeds: training and evaluation never meet the same environment.

- Training seed ``s`` runs ``training.envs`` environments, environment ``i`` seeded
  :func:`training_env_seed` ``(s, i) = (1000 s + i) mod 2**32`` (dm_control's ``RandomState``
  takes 32-bit seeds).
- Evaluation seed ``k`` runs the environment seeded :func:`evaluation_env_seed` ``(k) =
  EVAL_SEED_BASE + k``, far above every training environment of the first thousand training
  seeds; every policy and every run meets the same poses and sticker places on seed ``k``.

>>> training_env_seed(3, 2), evaluation_env_seed(5)
(3002, 1000005)
"""

from __future__ import annotations

__all__ = ["EVAL_SEED_BASE", "evaluation_env_seed", "training_env_seed"]

EVAL_SEED_BASE = 10**6
"""Evaluation seed ``k`` is environment seed ``EVAL_SEED_BASE + k``."""


def training_env_seed(seed: int, env: int) -> int:
    """The seed of environment ``env`` of a run with training seed ``seed``."""
    return (seed * 1000 + env) % 2**32


def evaluation_env_seed(k: int) -> int:
    """The environment seed of evaluation seed ``k``."""
    return EVAL_SEED_BASE + k
