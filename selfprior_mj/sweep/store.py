r"""What a seed grid keeps on disk, and the one way it is written and read back.

A grid is resumable because its state is its folder: every rerun of the same command reads what
earlier ones left and picks up where they stopped, and on a Ray cluster the trials write their
files on whichever node runs them while the report is pooled from all of them. Layout of
``out``::

    grid.json                      the spec, the backend, every trial (status, error, seed, ...)
    .grid.lock                     present while a grid command runs here (host and pid)
    eval.json episodes.csv ...     the pooled Fig. 8 report (write_outputs)
    runs/<preset>-seed<S>/         one run directory per model seed (train.py's layout) plus
        trial.json                 what the last attempt at this trial did (status, host, pid)
        trial_eval.json            its evaluation: protocol, metrics, the training it evaluated
        trial_eval.npz             its evaluation episodes step by step (the traces)

Every file goes through the package's one serialiser (:mod:`selfprior_mj.serialise`):
:func:`~selfprior_mj.serialise.to_json` makes a value plain JSON, and
:func:`~selfprior_mj.serialise.write_json` and :func:`write_evaluation` write through a hidden
partial file and an atomic rename, so that a reader (the next grid command, another node) sees the old file or the
new one, never half of one. ``trial_eval.json`` is written after its traces and is the marker
that a trial's evaluation is complete. The stored configuration and protocol are compared with
the spec's in the same plain form, so what was written and what is wanted compare equal exactly
when they are the same.
"""

from __future__ import annotations

import dataclasses
import os
import socket
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Self

import numpy as np

from selfprior_mj import config as configs
from selfprior_mj.evaluation.episode import EpisodeTrace
from selfprior_mj.evaluation.protocol import Episode, ProtocolConfig, episode_metrics
from selfprior_mj.serialise import (
    encode_json,
    load_json,
    read_json,
    to_json,
    write_json,
    write_npz,
)
from selfprior_mj.sweep.spec import EPISODE_SETTINGS, GridSpec

__all__ = [
    "GRID_FILE",
    "LOCK_FILE",
    "TRIAL_EVAL",
    "TRIAL_STATUS",
    "TRIAL_TRACES",
    "GridBusy",
    "GridLock",
    "config_dict",
    "config_differences",
    "load_json",
    "load_trial_evaluation",
    "protocol_key",
    "read_json",
    "to_json",
    "write_evaluation",
    "write_json",
]

GRID_FILE = "grid.json"
TRIAL_STATUS = "trial.json"
TRIAL_EVAL = "trial_eval.json"
TRIAL_TRACES = "trial_eval.npz"
LOCK_FILE = ".grid.lock"

_TRACE_ARRAYS = ("hand", "sticker", "attached", "distance", "on_grid")
"""The arrays every episode trace has; ``efe`` terms, ``tactile`` and ``touching`` may vary."""


# -- what stored runs are compared by ---------------------------------------------------------


def config_dict(config: configs.Config) -> dict:
    """A training configuration as it is stored."""
    return to_json(config.to_dict())


def config_differences(stored: dict, config: configs.Config) -> list[str]:
    """``section.field: stored vs wanted`` for every difference (empty: the same config)."""
    try:
        stored = config_dict(configs.Config.from_dict(stored))  # fills fields added since
    except (TypeError, ValueError) as err:
        return [f"unreadable config ({err})"]
    wanted = config_dict(config)
    differences = []
    for section in sorted(set(stored) | set(wanted)):
        a, b = stored.get(section), wanted.get(section)
        if isinstance(a, dict) and isinstance(b, dict):
            for key in sorted(set(a) | set(b)):
                if a.get(key) != b.get(key):
                    differences.append(
                        f"{section}.{key}: {a.get(key)!r} there, {b.get(key)!r} here"
                    )
        elif a != b:
            differences.append(f"{section}: {a!r} there, {b!r} here")
    return differences


def protocol_key(protocol: ProtocolConfig) -> dict:
    """The protocol's :data:`~selfprior_mj.sweep.spec.EPISODE_SETTINGS` as stored: a trial's
    evaluation is current when its ``trial_eval.json`` holds the same."""
    values = dataclasses.asdict(protocol)
    return to_json({key: values[key] for key in EPISODE_SETTINGS})


# -- a trial's evaluation ---------------------------------------------------------------------


def _key(episode: int, name: str) -> str:
    return f"e{episode}_{name}"


def _trace_arrays(episode: int, trace: Any) -> dict[str, np.ndarray]:
    arrays = {_key(episode, name): getattr(trace, name) for name in _TRACE_ARRAYS}
    arrays |= {_key(episode, f"efe_{term}"): values for term, values in trace.efe.items()}
    for name in ("tactile", "touching"):
        if getattr(trace, name) is not None:
            arrays[_key(episode, name)] = getattr(trace, name)
    return arrays


def _trace_record(episode: Any) -> dict:
    trace = episode.trace
    return {
        "policy": episode.policy,
        "seed": trace.seed,
        "attach_step": trace.attach_step,
        "reach_distance": trace.reach_distance,
        "efe_terms": list(trace.efe),
        "tactile": trace.tactile is not None,
        "patch": trace.patch,
        "hand_name": trace.hand_name,
        "metrics": episode.metrics,
    }


def write_evaluation(run_dir: Path, meta: dict, episodes: Sequence) -> None:
    """Writes a trial's evaluation: the traces first, then ``trial_eval.json`` (the marker),
    which is ``meta`` plus where the traces are and one record per episode."""
    arrays: dict[str, np.ndarray] = {}
    for i, episode in enumerate(episodes):
        arrays |= _trace_arrays(i, episode.trace)
    write_npz(run_dir / TRIAL_TRACES, arrays)
    records = [_trace_record(episode) for episode in episodes]
    write_json(run_dir / TRIAL_EVAL, meta | {"traces": TRIAL_TRACES, "episodes": records})


def load_trial_evaluation(spec: GridSpec, seed: int) -> tuple[str, list, dict]:
    """A finished trial's evaluation: its run name, its protocol episodes (``agent`` and
    ``phantom``, metrics recomputed from the traces) and its ``trial_eval.json``."""

    run_dir = spec.run_dir(seed)
    meta = load_json(run_dir / TRIAL_EVAL)
    episodes = []
    with np.load(run_dir / meta["traces"], allow_pickle=False) as data:
        for i, record in enumerate(meta["episodes"]):
            trace = EpisodeTrace(
                seed=record["seed"],
                attach_step=record["attach_step"],
                reach_distance=record["reach_distance"],
                **{name: data[_key(i, name)] for name in _TRACE_ARRAYS},
                efe={term: data[_key(i, f"efe_{term}")] for term in record["efe_terms"]},
                tactile=data[_key(i, "tactile")] if record["tactile"] else None,
                touching=data.get(_key(i, "touching")),
                patch=record.get("patch"),
                hand_name=record.get("hand_name"),
            )
            metrics = episode_metrics(
                trace, spec.protocol.reach_window, spec.protocol.quick_window
            )
            policy = record.get("policy", "agent")
            episodes.append(Episode(policy, meta["run"], trace, metrics))
    return meta["run"], episodes, meta


# -- the lock ---------------------------------------------------------------------------------


class GridBusy(RuntimeError):
    """Another grid command is using the same output folder."""


class GridLock:
    """``out/.grid.lock`` while a grid command runs there (a stale one is taken over)."""

    def __init__(self, out: Path) -> None:
        self.path = out / LOCK_FILE
        self.owner = {"host": socket.gethostname(), "pid": os.getpid()}

    def __enter__(self) -> Self:
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                holder = read_json(self.path) or {}
                if holder.get("host") == self.owner["host"] and not _alive(holder.get("pid")):
                    self.path.unlink(missing_ok=True)  # its command died: stale
                    continue
                raise GridBusy(
                    f"{self.path.parent} is in use by another grid command (pid "
                    f"{holder.get('pid')} on {holder.get('host')}); wait for it, or delete "
                    f"{self.path} if that command is gone"
                ) from None
            with os.fdopen(fd, "wb") as stream:
                stream.write(encode_json(self.owner))
            return self
        raise GridBusy(f"could not take {self.path}")

    def __exit__(self, *exc: object) -> None:
        self.path.unlink(missing_ok=True)


def _alive(pid: object) -> bool:
    if not isinstance(pid, int):
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
