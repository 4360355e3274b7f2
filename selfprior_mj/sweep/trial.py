"""One trial of a seed grid: one model seed, trained and then evaluated on the grid's env seeds.

A trial trains a run (:func:`~selfprior_mj.training.loop.train`) and evaluates it on the env
seeds (:func:`~selfprior_mj.evaluation.protocol.evaluate_runs`, without the random baseline,
which the grid runs once for the pooled report). It runs in a backend's worker
(:mod:`selfprior_mj.sweep.backends`), so :func:`run_trial` takes one picklable
:class:`TrialTask` and never raises: a failure comes back as a :class:`TrialResult` with its
error and traceback, and the grid goes on with the other seeds.

A trial picks up where an earlier attempt stopped, judged from its run directory alone: a
finished checkpoint and an evaluation of the current protocol (:func:`trial_finished`) is kept
as it is; a finished checkpoint without one is only evaluated; a checkpoint short of the
configured episodes resumes with ``train(..., resume=True)``; an empty directory trains afresh.
A run directory trained with another configuration is never touched: the trial fails and says
so. Each evaluation also measures how surprising the trial's self-prior finds the sticker
(:func:`self_prior_gap`), so that a grid report can say why a seed does not reach.
"""

from __future__ import annotations

import dataclasses
import math
import os
import socket
import time
import traceback
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from selfprior_mj import config as configs
from selfprior_mj.sweep.spec import GridSpec
from selfprior_mj.sweep.store import (
    TRIAL_EVAL,
    TRIAL_STATUS,
    TRIAL_TRACES,
    config_dict,
    config_differences,
    load_trial_evaluation,
    protocol_key,
    read_json,
    write_evaluation,
    write_json,
)

__all__ = [
    "STATUSES",
    "TrialResult",
    "TrialTask",
    "run_trial",
    "self_prior_gap",
    "skipped_trial",
    "trial_finished",
]

STATUSES = ("ok", "failed", "killed", "running", "pending")
"""``ok``: trained and evaluated; ``failed``: it raised; ``killed``: its process died or was
interrupted; ``running``: in progress (only in a ``grid.json`` written mid-grid); ``pending``:
never run (outside ``only``)."""


@dataclass
class TrialResult:
    """One trial (model seed) as ``grid.json`` reports it.

    Attributes:
        seed: The model seed (the trial's key).
        status: One of :data:`STATUSES`.
        action: What this call did: ``trained`` (from scratch), ``resumed`` (an interrupted
            run), ``evaluated`` (a finished run with no current evaluation), ``skipped``
            (finished before), or ``None`` (nothing ran).
        run_dir: The trial's run directory.
        error: ``ExceptionType: message`` of a failed or killed trial.
        traceback: The failed trial's traceback.
        episodes, updates, training_hours: Training done, from the checkpoint.
        evaluated, reached, removed: Evaluation episodes, and those that touched and removed
            the sticker within the reach window.
        self_prior_gap: How many nats less likely the trial's self-prior finds babbling frames
            that show the sticker away from the hand than sticker-free ones
            (:func:`self_prior_gap`; evaluation only, ``None`` without a self-prior).
        seconds: Wall time of this call's attempt.
        host, pid: Where the attempt ran.
    """

    seed: int
    status: str
    action: str | None = None
    run_dir: str = ""
    error: str | None = None
    traceback: str | None = None
    episodes: int | None = None
    updates: int | None = None
    training_hours: float | None = None
    evaluated: int | None = None
    reached: int | None = None
    removed: int | None = None
    self_prior_gap: float | None = None
    seconds: float | None = None
    host: str | None = None
    pid: int | None = None

    def to_dict(self) -> dict:
        """The trial as one entry of ``grid.json``'s ``trials``."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> TrialResult:
        """A trial back from ``grid.json`` (unknown keys are ignored)."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in names})


@dataclass(frozen=True)
class TrialTask:
    """What a backend sends to :func:`run_trial`: the spec, the seed, the grid call's attempt
    id (written to ``trial.json`` when the trial starts) and the torch threads to use."""

    spec: GridSpec
    seed: int
    attempt: str = ""
    threads: int = 1


# -- where a trial stands ---------------------------------------------------------------------


def _training_state(run_dir: Path, config: configs.Config) -> str:
    """``new``, ``interrupted`` or ``trained``; ``ValueError`` if the run directory holds a
    run of another configuration."""
    from selfprior_mj.run_dir import CHECKPOINT

    stored = read_json(run_dir / "config.json")
    checkpoint = run_dir / CHECKPOINT
    if stored is not None:
        differences = config_differences(stored, config)
        if differences:
            raise ValueError(
                f"{run_dir} holds a run of another configuration ({'; '.join(differences[:4])}"
                f"{' ...' if len(differences) > 4 else ''}); give the grid another --out, or "
                f"delete {run_dir} to retrain this seed"
            )
    elif checkpoint.exists():
        raise ValueError(f"{run_dir} has a checkpoint but no config.json: not a run to resume")
    if not checkpoint.exists():
        return "new"
    done = _progress(run_dir)["episodes"]
    return "trained" if done >= config.training.episodes else "interrupted"


def _progress(run_dir: Path) -> dict:
    """The checkpoint's ``progress``: episodes, updates and seconds of training so far."""
    from selfprior_mj.training.checkpoint import read_checkpoint

    return read_checkpoint(run_dir)["progress"]


def trial_finished(spec: GridSpec, seed: int) -> bool:
    """Whether model seed ``seed`` is done: a checkpoint at the configured number of episodes
    and an evaluation file of the current protocol (read from ``trial_eval.json``, which
    records the training it evaluated; the checkpoint itself is not loaded)."""
    from selfprior_mj.run_dir import CHECKPOINT

    run_dir = spec.run_dir(seed)
    meta = read_json(run_dir / TRIAL_EVAL)
    if (
        meta is None
        or not (run_dir / CHECKPOINT).is_file()
        or not (run_dir / TRIAL_TRACES).is_file()
    ):
        return False
    config = spec.config()
    return (
        meta.get("episodes_trained", -1) >= config.training.episodes
        and not config_differences(meta.get("config", {}), config)
        and meta.get("protocol") == protocol_key(spec.protocol)
    )


def skipped_trial(spec: GridSpec, seed: int) -> TrialResult:
    """The result of a finished trial (:func:`trial_finished`) that a grid call skips, from
    what its ``trial_eval.json`` records."""
    meta = read_json(spec.run_dir(seed) / TRIAL_EVAL) or {}
    return TrialResult(
        seed,
        "ok",
        "skipped",
        str(spec.run_dir(seed)),
        episodes=meta.get("episodes_trained"),
        updates=meta.get("updates"),
        training_hours=meta.get("training_hours"),
        **meta.get("summary", {}),
        self_prior_gap=_gap(meta.get("self_prior_by_frame_type")),
    )


# -- what a trial measures --------------------------------------------------------------------


def self_prior_gap(frame_types: dict[str, dict[str, float]]) -> float:
    """Mean log-density of sticker-free frames minus that of frames showing the sticker away
    from the hand (``sticker/no_touch``, ``sticker/touch_elsewhere``), each type weighted by
    its frame count, from :func:`~selfprior_mj.probes.diagnostics.self_prior_by_frame_type`.
    Positive: the sticker is surprising, the drive to reach exists."""

    def mean(names: tuple[str, ...]) -> float:
        rows = [frame_types[n] for n in names if frame_types[n]["frames"]]
        frames = sum(r["frames"] for r in rows)
        return sum(r["log_prob"] * r["frames"] for r in rows) / frames if frames else math.nan

    clean = mean(("clean/no_touch", "clean/touch"))
    return clean - mean(("sticker/no_touch", "sticker/touch_elsewhere"))


def _gap(frame_types: dict | None) -> float | None:
    return self_prior_gap(frame_types) if frame_types else None


def _frame_types(run_dir: Path, config: configs.Config, spec: GridSpec) -> dict | None:
    """The trial's self-prior by frame type on its env seeds' babbling (train.py logs the
    same), so that a grid report can say why a seed does not reach; ``None`` without one."""
    if config.efe.self_prior <= 0:
        return None
    from selfprior_mj.probes.diagnostics import self_prior_by_frame_type
    from selfprior_mj.training.loop import load_checkpoint

    _, agent, _ = load_checkpoint(run_dir)
    return self_prior_by_frame_type(
        agent,
        config.training.task,
        seeds=spec.env_seeds,
        episode_length=spec.protocol.episode_length,
        attach_step=spec.protocol.attach_step,
        babbling_bias=config.training.babbling_bias or None,
    )


def _counts(episodes: Iterable) -> dict:
    metrics = [e.metrics for e in episodes if e.policy == "agent"]
    return {
        "evaluated": len(metrics),
        "reached": sum(bool(m["reached"]) for m in metrics),
        "removed": sum(bool(m["removed"]) for m in metrics),
    }


# -- one trial --------------------------------------------------------------------------------


def run_trial(task: TrialTask) -> TrialResult:
    """Trains (or resumes) and evaluates one model seed; never raises.

    Runs in a backend's worker. Sets ``torch.set_num_threads(task.threads)``, writes
    ``trial.json`` (``running``, with the attempt id, host and pid), brings the run to the
    configured number of episodes (fresh, resumed, or already there), evaluates it on the env
    seeds unless its evaluation is current, and returns the trial's :class:`TrialResult`:
    ``ok``, or ``failed`` with the exception and its traceback.
    """
    import torch

    from selfprior_mj.evaluation.protocol import evaluate_runs
    from selfprior_mj.training.loop import train

    torch.set_num_threads(task.threads)
    start = time.perf_counter()
    spec, seed = task.spec, task.seed
    run_dir = spec.run_dir(seed)
    result = TrialResult(
        seed=seed,
        status="running",
        run_dir=str(run_dir),
        host=socket.gethostname(),
        pid=os.getpid(),
    )
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        write_json(run_dir / TRIAL_STATUS, result.to_dict() | {"attempt": task.attempt})
        config = spec.config()
        state = _training_state(run_dir, config)
        if state == "new":
            train(config, run_dir, seed=seed, progress=False, threads=task.threads)
            result.action = "trained"
        elif state == "interrupted":
            train(config, run_dir, seed=seed, resume=True, progress=False, threads=task.threads)
            result.action = "resumed"
        else:
            result.action = "evaluated"
        progress = _progress(run_dir)
        if result.action == "evaluated" and trial_finished(spec, seed):
            result.action = "skipped"
            _, episodes, _ = load_trial_evaluation(spec, seed)
        else:
            protocol = dataclasses.replace(spec.protocol, baselines=False)
            evaluation = evaluate_runs([run_dir], protocol, progress=False)
            episodes = evaluation.episodes
            meta = {
                "seed": seed,
                "run": evaluation.runs[0],
                "task": evaluation.task,
                "episodes_trained": progress["episodes"],
                "updates": progress["updates"],
                "training_hours": progress["seconds"] / 3600,
                "config": config_dict(config),
                "protocol": protocol_key(spec.protocol),
                "geometry": evaluation.geometry,
                "summary": _counts(episodes),
                "self_prior_by_frame_type": _frame_types(run_dir, config, spec),
            }
            write_evaluation(run_dir, meta, episodes)
        result.status = "ok"
        result.episodes = progress["episodes"]
        result.updates = progress["updates"]
        result.training_hours = progress["seconds"] / 3600
        for key, value in _counts(episodes).items():
            setattr(result, key, value)
        frame_types = (read_json(run_dir / TRIAL_EVAL) or {}).get("self_prior_by_frame_type")
        result.self_prior_gap = _gap(frame_types)
    except Exception as err:  # noqa: BLE001 - a trial reports its failure, the grid goes on
        result.status = "failed"
        result.error = f"{type(err).__name__}: {err}"
        result.traceback = traceback.format_exc()
    result.seconds = time.perf_counter() - start
    try:
        write_json(run_dir / TRIAL_STATUS, result.to_dict() | {"attempt": task.attempt})
    except OSError:
        pass
    return result
