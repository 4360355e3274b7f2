"""Checkpoints of a run: written so that a crash loses at most one interval, read so that a file
from elsewhere cannot run code.

A checkpoint holds plain containers, tensors and numbers only (networks, optimisers, progress and
every random stream of the training), and is read with ``torch.load(..., weights_only=True)``,
which refuses anything else: a checkpoint from a shared filesystem or a colleague can at worst
fail to load, never execute code.

Writing: the new checkpoint goes to a hidden partial file, is flushed to disk (``fsync``), and
replaces ``checkpoint.pt`` by an atomic rename, after the checkpoint it replaces has been kept as
``checkpoint.previous.pt``. ``checkpoint.pt`` is therefore always a complete file; if it is
damaged all the same (a disk, a copy cut short), the previous one is one interval older.
"""

from __future__ import annotations

import os
import pickle
import shutil
from pathlib import Path

import torch

from selfprior_mj.run_dir import CHECKPOINT, PREVIOUS

__all__ = ["CHECKPOINT", "PREVIOUS", "CheckpointError", "read_checkpoint", "write_checkpoint"]


class CheckpointError(ValueError):
    """A checkpoint that cannot be read: truncated, corrupt, or holding objects beyond tensors
    and plain containers. Its message is one line that names the file and what to do."""


def _fsync_directory(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # a platform without directory handles: the rename is as durable as it gets
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_checkpoint(run_dir: str | Path, state: dict) -> Path:
    """Writes ``state`` as ``run_dir/checkpoint.pt``, keeping the one it replaces as
    ``checkpoint.previous.pt``; returns the path."""
    run_dir = Path(run_dir)
    path, previous = run_dir / CHECKPOINT, run_dir / PREVIOUS
    partial = run_dir / f".{CHECKPOINT}.partial"
    with open(partial, "wb") as f:
        torch.save(state, f)
        f.flush()
        os.fsync(f.fileno())
    if path.exists():
        # A second name for the current checkpoint first, so that checkpoint.pt never goes
        # missing: a hard link where the filesystem has them, a copy where not.
        kept = run_dir / f".{PREVIOUS}.partial"
        kept.unlink(missing_ok=True)
        try:
            os.link(path, kept)
        except OSError:
            shutil.copyfile(path, kept)
        os.replace(kept, previous)
    os.replace(partial, path)
    _fsync_directory(run_dir)
    return path


def read_checkpoint(path: str | Path) -> dict:
    """Reads a checkpoint (a run directory or the file itself) without unpickling anything but
    tensors and plain containers; raises :class:`CheckpointError` (one line) if it cannot.

    Example:
        >>> import tempfile
        >>> run = Path(tempfile.mkdtemp())
        >>> _ = write_checkpoint(run, {"progress": {"episodes": 8}})
        >>> read_checkpoint(run)["progress"]
        {'episodes': 8}
        >>> _ = (run / CHECKPOINT).write_bytes(b"torn")
        >>> read_checkpoint(run)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        selfprior_mj.training.checkpoint.CheckpointError: ... is truncated or corrupt ...
    """
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT
    if not path.is_file():
        raise FileNotFoundError(f"no {path.name} in {path.parent}: nothing to resume or load")
    previous = path.parent / PREVIOUS
    fallback = (
        f"; the previous checkpoint {previous} is one interval older: copy it over {path} to "
        "go on from there"
        if previous.is_file() and previous != path
        else "; retrain the run, or restore the file from a copy"
    )
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - whatever a damaged file raises, one line for it
        if isinstance(err, pickle.UnpicklingError) and "weights_only" in str(err).replace(
            "Weights only", "weights_only"
        ):
            raise CheckpointError(
                f"{path} holds objects other than tensors and plain containers; it is not "
                "loaded, since unpickling them could run code (if you trust its source, load "
                "it yourself with torch.load(..., weights_only=False))"
            ) from None
        raise CheckpointError(
            f"{path} is truncated or corrupt ({_reason(err)}){fallback}"
        ) from None
    if not isinstance(state, dict):
        raise CheckpointError(f"{path} is not a selfprior-mj checkpoint (no dict inside)")
    return state


def _reason(err: BaseException) -> str:
    """The first line of an exception's message, for a one-line error."""
    text = str(err).strip().splitlines()
    return (text[0] if text else type(err).__name__)[:160]
