r"""Episode replay: whole episodes in, fixed-length sequences out.

Each stored step ``t`` holds the observation :math:`o_t` and the action that led to it,
:math:`a_{t-1}` (``prev_action``; zero at ``t = 0``, where ``is_first`` is set), so that a sampled
sequence pairs every observation with the action before it, as the RSSM consumes them. Sequences
never cross an episode boundary. Touch is stored as uint8 (the height law's intensities are
multiples of 0.05, stored to within 0.002), one array per skin patch under the patch's
observation name (``tactile`` on the bodies with one), in episode files and in sampled batches.

Each episode carries its kind: ``sticker`` (whether the caregiver attached one) and ``policy``
(``random`` or ``agent``): data-collection facts, as in the paper's replay grouping, not
per-step evaluation quantities. An episode collected for a learned cost
(:class:`~selfprior_mj.efe.LearnedCost`) also holds its per-step target, ``cost_target``, which
sampled batches carry when every sequence has one.
"""

from __future__ import annotations

import collections
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from selfprior_mj.serialise import write_npz

__all__ = ["Episode", "Replay"]

_COST_TARGET_NAMES = ("cost_target", "privileged")
"""Names a learned cost's per-step target is read under; :meth:`Episode.save` writes the first."""


@dataclass
class Episode:
    """One episode of ``T + 1`` observations.

    ``skin`` holds each patch's touch ``(T + 1, U, V)`` as uint8 under its observation name; a
    bare array is the one patch ``tactile``.
    """

    skin: Mapping[str, np.ndarray]
    proprioception: np.ndarray  # (T + 1, n) float32, raw units (rad, m)
    prev_action: np.ndarray  # (T + 1, A) float32; row 0 is zeros
    sticker: bool
    policy: str
    cost_target: np.ndarray | None = None  # (T + 1,) float32: the learned cost's target

    def __post_init__(self) -> None:
        if isinstance(self.skin, np.ndarray):
            self.skin = {"tactile": self.skin}
        self.skin = dict(self.skin)
        n = len(self.proprioception)
        lengths = {patch: len(frames) for patch, frames in self.skin.items()}
        if not self.skin or len(self.prev_action) != n or set(lengths.values()) != {n}:
            raise ValueError(
                f"episode arrays disagree in length: skin {lengths}, "
                f"proprioception {n}, prev_action {len(self.prev_action)}"
            )
        wrong = [patch for patch, frames in self.skin.items() if frames.dtype != np.uint8]
        if wrong:
            raise ValueError(f"episode touch must be uint8 (use Episode.quantise): {wrong}")

    def __len__(self) -> int:
        return len(self.proprioception)

    @staticmethod
    def quantise(tactile: np.ndarray) -> np.ndarray:
        return np.round(np.clip(tactile, 0.0, 1.0) * 255).astype(np.uint8)

    def save(self, path: str | Path) -> None:
        arrays = {
            **self.skin,
            "proprioception": self.proprioception,
            "prev_action": self.prev_action,
            "sticker": np.array(self.sticker),
            "policy": np.array(self.policy),
        }
        if self.cost_target is not None:
            arrays["cost_target"] = self.cost_target
        write_npz(path, arrays)

    @classmethod
    def load(cls, path: str | Path) -> Episode:
        """An episode :meth:`save` wrote. The learned cost's target is also read under the name
        ``privileged``, which the privileged preset's episodes may carry it as, so that their
        run directories still resume and load."""
        with np.load(path) as data:
            target = next((data[k] for k in _COST_TARGET_NAMES if k in data.files), None)
            return cls(
                skin={k: data[k] for k in data.files if k.startswith("tactile")},
                proprioception=data["proprioception"],
                prev_action=data["prev_action"],
                sticker=bool(data["sticker"]),
                policy=str(data["policy"]),
                cost_target=target,
            )


class Replay:
    """The most recent ``capacity`` episodes, sampled as ``(B, L)`` sequences.

    Example:
        >>> replay = Replay(capacity=2)
        >>> T = 10
        >>> replay.add(Episode(np.zeros((T, 80, 30), np.uint8), np.zeros((T, 3), np.float32),
        ...                    np.zeros((T, 3), np.float32), sticker=False, policy="random"))
        >>> batch = replay.sample(4, 5, np.random.default_rng(0))
        >>> batch["tactile"].shape, batch["is_first"].shape
        ((4, 5, 80, 30), (4, 5))
    """

    def __init__(self, capacity: int) -> None:
        self.episodes: collections.deque[Episode] = collections.deque(maxlen=capacity)

    def add(self, episode: Episode) -> None:
        self.episodes.append(episode)

    def __len__(self) -> int:
        return len(self.episodes)

    @property
    def steps(self) -> int:
        return sum(len(e) for e in self.episodes)

    def sample(self, batch: int, length: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``batch`` sequences of ``length`` steps, each from an episode drawn uniformly from the
        replay (the paper says no more), then uniform over start steps, with each sequence's
        episode kind: ``sticker`` and ``random`` (collected by babbling rather than by the
        policy), and ``cost_target`` ``(B, L)`` when every sequence's episode has one; touch in
        [0, 1] under each patch's name."""
        usable = [e for e in self.episodes if len(e) >= length]
        if not usable:
            raise ValueError(f"no episode in replay has {length} steps")
        picked = [usable[i] for i in rng.integers(len(usable), size=batch)]
        patches = list(picked[0].skin)
        skin: dict[str, list[np.ndarray]] = {patch: [] for patch in patches}
        proprio, action, first, sticker, random, target = [], [], [], [], [], []
        for episode in picked:
            start = int(rng.integers(len(episode) - length + 1))
            window = slice(start, start + length)
            for patch in patches:
                skin[patch].append(episode.skin[patch][window])
            proprio.append(episode.proprioception[window])
            action.append(episode.prev_action[window])
            is_first = np.zeros(length, dtype=bool)
            is_first[0] = start == 0
            first.append(is_first)
            sticker.append(episode.sticker)
            random.append(episode.policy == "random")
            if episode.cost_target is not None:
                target.append(episode.cost_target[window])
        out = {
            **{
                patch: np.stack(frames).astype(np.float32) / 255.0
                for patch, frames in skin.items()
            },
            "proprioception": np.stack(proprio),
            "prev_action": np.stack(action),
            "is_first": np.stack(first),
            "sticker": np.array(sticker),
            "random": np.array(random),
        }
        if len(target) == batch:
            out["cost_target"] = np.stack(target)
        return out
