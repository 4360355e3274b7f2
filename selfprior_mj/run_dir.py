"""The layout of a run directory, in one place.

``train.py`` (``selfprior-mj train``) writes, ``--resume`` and ``evaluate`` read::

    runs/<name>/
      config.json             the resolved Config (``Config.to_dict``)
      run.json                seed, threads, versions, git commit, command; lengthenings
      checkpoint.pt           networks, optimisers, progress, every random stream
      checkpoint.previous.pt  the one before it (``training.checkpoint``)
      episodes/               the replay, one ``.npz`` per episode
      tb/                     TensorBoard logs
      eval.jsonl              the periodic evaluations, one JSON line each
      evaluation/             the final protocol's outputs (``evaluation.report``)
      probes.json             the research probes, where asked for (``selfprior_mj.probes``)
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from selfprior_mj.serialise import load_json, to_json, write_json

__all__ = ["CHECKPOINT", "PREVIOUS", "RunDir"]

CHECKPOINT = "checkpoint.pt"
PREVIOUS = "checkpoint.previous.pt"


@dataclass(frozen=True)
class RunDir:
    """Paths of one run directory (nothing is created or read until asked)."""

    root: Path

    def __init__(self, root: str | Path) -> None:
        object.__setattr__(self, "root", Path(root))

    @property
    def name(self) -> str:
        return self.root.name

    @property
    def config(self) -> Path:
        return self.root / "config.json"

    @property
    def record(self) -> Path:
        return self.root / "run.json"

    @property
    def checkpoint(self) -> Path:
        return self.root / CHECKPOINT

    @property
    def previous_checkpoint(self) -> Path:
        return self.root / PREVIOUS

    @property
    def episodes(self) -> Path:
        return self.root / "episodes"

    @property
    def tensorboard(self) -> Path:
        return self.root / "tb"

    @property
    def eval_log(self) -> Path:
        return self.root / "eval.jsonl"

    @property
    def evaluation(self) -> Path:
        return self.root / "evaluation"

    @property
    def probes(self) -> Path:
        return self.root / "probes.json"

    def has_checkpoint(self) -> bool:
        return self.checkpoint.is_file()

    def require_checkpoint(self, doing: str = "resume or load") -> None:
        """``FileNotFoundError`` unless the run has a checkpoint."""
        if not self.has_checkpoint():
            raise FileNotFoundError(f"no {CHECKPOINT} in {self.root}: nothing to {doing}")

    def check_trained(self) -> RunDir:
        """Itself if it is a trained run (a directory with a checkpoint), else a
        ``FileNotFoundError`` that says which of the two it is not."""
        if not self.root.is_dir():
            what = "is not a directory" if self.root.exists() else "does not exist"
            raise FileNotFoundError(f"run directory {self.root} {what}")
        if not self.has_checkpoint():
            raise FileNotFoundError(
                f"{self.root} is not a trained run: it has no {CHECKPOINT} "
                "(train one with train.py)"
            )
        return self

    def read_json(self, path: Path) -> dict:
        return load_json(path)

    def write_json(self, path: Path, value: dict) -> None:
        """Writes one of the run's JSON files (:func:`~selfprior_mj.serialise.write_json`)."""
        write_json(path, value)

    def append_eval(self, record: dict) -> None:
        """Appends one periodic evaluation to ``eval.jsonl``."""
        with open(self.eval_log, "a") as f:
            f.write(json.dumps(to_json(record)) + "\n")
