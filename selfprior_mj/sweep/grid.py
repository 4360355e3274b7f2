r"""Seed grids: train M model seeds, evaluate each on N env seeds, pool one report.

The paper's Fig. 8b pools 64 experiments = 8 model seeds x 8 env seeds: 8 agents trained with
different seeds, each evaluated on the same 8 evaluation episodes of the Fig. 8 protocol
(:mod:`selfprior_mj.evaluation.protocol`). :func:`run_grid` runs such a grid. A **trial** is one
model seed: train a run (:func:`~selfprior_mj.training.loop.train`), then evaluate it on the
env seeds (:func:`~selfprior_mj.evaluation.protocol.evaluate_runs`, without the random
baseline). Trials run in parallel on a backend (:mod:`selfprior_mj.sweep.backends`): spawned
processes of this machine by default, or Ray tasks on a local Ray instance or a cluster. The
results are then pooled, whichever backend ran them: the agent's episodes of every finished
trial and the random baseline on the same env seeds go through
:func:`~selfprior_mj.evaluation.report.write_outputs` (``eval.json``, ``episodes.csv``,
``traces.npz``, the figures), and ``grid.json`` records every trial's status.

Layout of ``out``::

    grid.json                      the spec, the backend, every trial (status, error, seed, ...)
    eval.json episodes.csv ...     the pooled Fig. 8 report (write_outputs)
    runs/<preset>-seed<S>/         one run directory per model seed (train.py's layout) plus
        trial.json                 what the last attempt at this trial did (status, host, pid)
        trial_eval.json            its evaluation: protocol, metrics, the training it evaluated
        trial_eval.npz             its evaluation episodes step by step (the traces)

Trials are keyed by model seed and every rerun of the same command picks up where the last one
stopped: a trial whose run directory holds a finished run (a checkpoint at the configured number
of episodes, and an evaluation file of the current protocol) is skipped; one with a finished
checkpoint but no current evaluation is only evaluated; an interrupted one (a checkpoint short
of the configured episodes) resumes with ``train(..., resume=True)``; any other starts afresh.
``only`` runs a subset (e.g. the one trial that failed) and still pools every finished trial.
A failed trial (it raised) or a killed one (its process died) is reported with its seed, status
and error and does not stop the others. A run directory trained with another configuration is
never touched: the trial fails and says so.

On a Ray cluster, ``out`` must be a path every node sees (a shared filesystem), since trials
write their run directories where they run and the report is pooled from them.

Example (2 x 2 on the debug preset, a few seconds)::

    from selfprior_mj.evaluation.protocol import ProtocolConfig
    from selfprior_mj.sweep import GridSpec, run_grid

    spec = GridSpec(
        "runs/grid-debug", preset="debug", model_seeds=(0, 1),
        protocol=ProtocolConfig(seeds=(0, 1), attach_step=5, episode_length=30),
    )
    result = run_grid(spec)   # LocalBackend(): one process per core
    [t.status for t in result.trials]   # ['ok', 'ok']
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import socket
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Self

import numpy as np

from selfprior_mj import config as configs
from selfprior_mj.evaluation.protocol import ProtocolConfig, ProtocolResult
from selfprior_mj.sweep.backends import Backend, LocalBackend, Lost

__all__ = [
    "GRID_FILE",
    "GridBusy",
    "GridResult",
    "GridSpec",
    "TrialResult",
    "TrialTask",
    "load_trial_evaluation",
    "parse_seeds",
    "run_grid",
    "run_trial",
    "self_prior_gap",
    "trial_finished",
]

GRID_FILE = "grid.json"
TRIAL_STATUS = "trial.json"
TRIAL_EVAL = "trial_eval.json"
TRIAL_TRACES = "trial_eval.npz"
LOCK_FILE = ".grid.lock"
STATUSES = ("ok", "failed", "killed", "running", "pending")
"""``ok``: trained and evaluated; ``failed``: it raised; ``killed``: its process died or was
interrupted; ``running``: in progress (only in a ``grid.json`` written mid-grid); ``pending``:
never run (outside ``only``)."""

# Protocol settings that change the evaluation episodes; the others (intervals, the random
# baseline) only change the pooled report.
_EPISODE_SETTINGS = (
    "task",
    "seeds",
    "attach_step",
    "episode_length",
    "reach_window",
    "deterministic",
    "record_tactile",
)


def parse_seeds(text: str) -> tuple[int, ...]:
    """Model seeds from ``"0-7"``, ``"3"``, ``"0,2,5-6"`` (ranges inclusive, in order given).

    Example:
        >>> parse_seeds("0-3,7")
        (0, 1, 2, 3, 7)
    """
    seeds: list[int] = []
    for part in text.replace(" ", "").split(","):
        if not part:
            continue
        low, dash, high = part.partition("-")
        try:
            first, last = int(low), int(high if dash else low)
        except ValueError:
            raise ValueError(
                f"bad seed list {text!r}: use numbers and ranges, e.g. 0-7 or 0,2,5-6"
            ) from None
        if last < first:
            raise ValueError(f"bad seed range {part!r}: {last} < {first}")
        seeds.extend(range(first, last + 1))
    if not seeds:
        raise ValueError(f"no seeds in {text!r}")
    if len(set(seeds)) < len(seeds):
        raise ValueError(f"seed list {text!r} names a seed twice")
    return tuple(seeds)


@dataclass(frozen=True)
class GridSpec:
    """What a grid trains and how it evaluates (picklable: it travels to every trial).

    Arguments:
        out: The grid's folder (see the module docstring); made absolute.
        preset: Training preset (:data:`selfprior_mj.config.PRESETS`).
        overrides: ``section.field=value`` overrides (:func:`selfprior_mj.config.apply_overrides`).
        model_seeds: Training seeds, one trial each (the paper: 8).
        protocol: The Fig. 8 protocol; its ``seeds`` are the env seeds every trial is evaluated
            on (the paper: 8), ``baselines`` adds the random policy and the training babbler to
            the pooled report, ``phantom`` each trial's phantom-sticker control.
    """

    out: Path
    preset: str = "cpu"
    overrides: tuple[str, ...] = ()
    model_seeds: tuple[int, ...] = tuple(range(8))
    protocol: ProtocolConfig = field(default_factory=lambda: ProtocolConfig(seeds=range(8)))

    def __post_init__(self) -> None:
        object.__setattr__(self, "out", Path(self.out).absolute())
        object.__setattr__(self, "overrides", tuple(self.overrides))
        object.__setattr__(self, "model_seeds", tuple(int(s) for s in self.model_seeds))
        if not self.model_seeds:
            raise ValueError("a grid needs at least one model seed")
        if len(set(self.model_seeds)) < len(self.model_seeds):
            raise ValueError(f"model seeds repeat: {self.model_seeds}")
        if min(self.model_seeds) < 0:
            raise ValueError(f"model seeds must not be negative: {self.model_seeds}")
        self.config()  # unknown presets and bad overrides fail here, before anything runs

    def config(self) -> configs.Config:
        """The resolved training configuration of every trial."""
        return configs.apply_overrides(configs.preset(self.preset), list(self.overrides))

    @property
    def env_seeds(self) -> tuple[int, ...]:
        """The evaluation seeds ``k`` (environment seed ``EVAL_SEED_BASE + k``)."""
        return self.protocol.seeds

    @property
    def experiments(self) -> int:
        """Model seeds x env seeds (the paper's Fig. 8b: 8 x 8 = 64)."""
        return len(self.model_seeds) * len(self.env_seeds)

    def run_dir(self, seed: int) -> Path:
        """The run directory of model seed ``seed``."""
        return self.out / "runs" / f"{self.preset}-seed{seed}"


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


@dataclass
class GridResult:
    """What :func:`run_grid` did: every trial of the grid (in model-seed order), the pooled
    protocol result (``None`` when no trial has finished) and the files written."""

    spec: GridSpec
    trials: list[TrialResult]
    protocol: ProtocolResult | None
    paths: dict[str, Path]

    def of(self, status: str) -> list[TrialResult]:
        """The trials with ``status``."""
        return [t for t in self.trials if t.status == status]

    @property
    def complete(self) -> bool:
        """Every trial of the grid has finished."""
        return all(t.status == "ok" for t in self.trials)


# -- files ------------------------------------------------------------------------------------


def _jsonable(value: object) -> object:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def _write_json(path: Path, value: object) -> None:
    """Writes JSON atomically (a reader sees the old file or the new one, never half)."""
    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(json.dumps(_jsonable(value), indent=2) + "\n")
    os.replace(partial, path)


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _config_dict(config: configs.Config) -> dict:
    return json.loads(json.dumps(config.to_dict()))


def _config_differences(stored: dict, config: configs.Config) -> list[str]:
    """``section.field: stored vs wanted`` for every difference (empty: the same config)."""
    try:
        stored = _config_dict(configs.Config.from_dict(stored))  # fills fields added since
    except (TypeError, ValueError) as err:
        return [f"unreadable config ({err})"]
    wanted = _config_dict(config)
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


def _protocol_key(protocol: ProtocolConfig) -> dict:
    values = dataclasses.asdict(protocol)
    return _jsonable({key: values[key] for key in _EPISODE_SETTINGS})


# -- one trial --------------------------------------------------------------------------------


def _training_state(run_dir: Path, config: configs.Config) -> str:
    """``new``, ``interrupted`` or ``trained``; ``ValueError`` if the run directory holds a
    run of another configuration."""
    from selfprior_mj.run_dir import CHECKPOINT

    stored = _read_json(run_dir / "config.json")
    checkpoint = run_dir / CHECKPOINT
    if stored is not None:
        differences = _config_differences(stored, config)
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
    meta = _read_json(run_dir / TRIAL_EVAL)
    if (
        meta is None
        or not (run_dir / CHECKPOINT).is_file()
        or not (run_dir / TRIAL_TRACES).is_file()
    ):
        return False
    config = spec.config()
    return (
        meta.get("episodes_trained", -1) >= config.training.episodes
        and not _config_differences(meta.get("config", {}), config)
        and meta.get("protocol") == _protocol_key(spec.protocol)
    )


def _save_evaluation(run_dir: Path, meta: dict, episodes: Sequence) -> None:
    """Writes a trial's evaluation: the traces first, then ``trial_eval.json`` (the marker)."""
    arrays, records = {}, []
    for i, episode in enumerate(episodes):
        trace = episode.trace
        for name in ("hand", "sticker", "attached", "distance", "on_grid"):
            arrays[f"e{i}_{name}"] = getattr(trace, name)
        for term, values in trace.efe.items():
            arrays[f"e{i}_efe_{term}"] = values
        if trace.tactile is not None:
            arrays[f"e{i}_tactile"] = trace.tactile
        if trace.touching is not None:
            arrays[f"e{i}_touching"] = trace.touching
        records.append(
            {
                "policy": episode.policy,
                "seed": trace.seed,
                "attach_step": trace.attach_step,
                "reach_distance": trace.reach_distance,
                "efe_terms": list(trace.efe),
                "tactile": trace.tactile is not None,
                "metrics": episode.metrics,
            }
        )
    partial = run_dir / f".{TRIAL_TRACES}.partial"
    with partial.open("wb") as stream:
        np.savez_compressed(stream, **arrays)
    os.replace(partial, run_dir / TRIAL_TRACES)
    _write_json(run_dir / TRIAL_EVAL, meta | {"traces": TRIAL_TRACES, "episodes": records})


def load_trial_evaluation(spec: GridSpec, seed: int) -> tuple[str, list, dict]:
    """A finished trial's evaluation: its run name, its protocol episodes (``agent`` and
    ``phantom``, metrics recomputed from the traces) and its ``trial_eval.json``."""
    from selfprior_mj.evaluation.episode import EpisodeTrace
    from selfprior_mj.evaluation.protocol import Episode, episode_metrics

    run_dir = spec.run_dir(seed)
    meta = json.loads((run_dir / TRIAL_EVAL).read_text())
    episodes = []
    with np.load(run_dir / meta["traces"], allow_pickle=False) as data:
        for i, record in enumerate(meta["episodes"]):
            trace = EpisodeTrace(
                seed=record["seed"],
                attach_step=record["attach_step"],
                reach_distance=record["reach_distance"],
                hand=data[f"e{i}_hand"],
                sticker=data[f"e{i}_sticker"],
                attached=data[f"e{i}_attached"],
                distance=data[f"e{i}_distance"],
                on_grid=data[f"e{i}_on_grid"],
                efe={term: data[f"e{i}_efe_{term}"] for term in record["efe_terms"]},
                tactile=data[f"e{i}_tactile"] if record["tactile"] else None,
                touching=data.get(f"e{i}_touching"),
            )
            metrics = episode_metrics(
                trace, spec.protocol.reach_window, spec.protocol.quick_window
            )
            policy = record.get("policy", "agent")
            episodes.append(Episode(policy, meta["run"], trace, metrics))
    return meta["run"], episodes, meta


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
        _write_json(run_dir / TRIAL_STATUS, result.to_dict() | {"attempt": task.attempt})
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
                "config": _config_dict(config),
                "protocol": _protocol_key(spec.protocol),
                "geometry": evaluation.geometry,
                "summary": _counts(episodes),
                "self_prior_by_frame_type": _frame_types(run_dir, config, spec),
            }
            _save_evaluation(run_dir, meta, episodes)
        result.status = "ok"
        result.episodes = progress["episodes"]
        result.updates = progress["updates"]
        result.training_hours = progress["seconds"] / 3600
        for key, value in _counts(episodes).items():
            setattr(result, key, value)
        frame_types = (_read_json(run_dir / TRIAL_EVAL) or {}).get("self_prior_by_frame_type")
        result.self_prior_gap = self_prior_gap(frame_types) if frame_types else None
    except Exception as err:  # noqa: BLE001 - a trial reports its failure, the grid goes on
        result.status = "failed"
        result.error = f"{type(err).__name__}: {err}"
        result.traceback = traceback.format_exc()
    result.seconds = time.perf_counter() - start
    try:
        _write_json(run_dir / TRIAL_STATUS, result.to_dict() | {"attempt": task.attempt})
    except OSError:
        pass
    return result


# -- the grid ---------------------------------------------------------------------------------


class GridBusy(RuntimeError):
    """Another grid command is using the same output folder."""


class _Lock:
    """``out/.grid.lock`` while a grid command runs there (a stale one is taken over)."""

    def __init__(self, out: Path) -> None:
        self.path = out / LOCK_FILE
        self.owner = {"host": socket.gethostname(), "pid": os.getpid()}

    def __enter__(self) -> Self:
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                holder = _read_json(self.path) or {}
                if holder.get("host") == self.owner["host"] and not _alive(holder.get("pid")):
                    self.path.unlink(missing_ok=True)  # its command died: stale
                    continue
                raise GridBusy(
                    f"{self.path.parent} is in use by another grid command (pid "
                    f"{holder.get('pid')} on {holder.get('host')}); wait for it, or delete "
                    f"{self.path} if that command is gone"
                ) from None
            with os.fdopen(fd, "w") as stream:
                json.dump(self.owner, stream)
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


def _started(spec: GridSpec, seed: int, attempt: str) -> bool:
    """Whether this grid call's attempt at ``seed`` began (its ``trial.json`` says so)."""
    status = _read_json(spec.run_dir(seed) / TRIAL_STATUS) or {}
    return status.get("attempt") == attempt


def _episodes_done(run_dir: Path) -> int:
    try:
        return sum(1 for _ in (run_dir / "episodes").glob("*.npz"))
    except OSError:
        return 0


def _line(done: int, total: int, trial: TrialResult, spec: GridSpec) -> str:
    head = f"[{done}/{total}] seed {trial.seed}:"
    if trial.status == "ok":
        training = f"{trial.episodes} episodes, {trial.updates} updates"
        what = {
            "trained": f"trained {training}",
            "resumed": f"resumed and trained to {training}",
            "evaluated": f"evaluated (already trained: {training})",
            "skipped": f"already finished ({training})",
        }.get(trial.action or "", training)
        gap = (
            f"; self-prior: sticker frames {trial.self_prior_gap:.1f} nats below clean ones"
            if trial.self_prior_gap is not None
            else ""
        )
        return (
            f"{head} ok, {what}; reached {trial.reached}/{trial.evaluated}, "
            f"removed {trial.removed}/{trial.evaluated}{gap} ({trial.seconds or 0:.1f} s)"
        )
    where = f"its traceback is in {spec.out / GRID_FILE}; " if trial.traceback else ""
    return (
        f"{head} {trial.status.upper()}: {trial.error}\n"
        f"    {where}rerun it alone with --only {trial.seed}"
    )


def run_grid(
    spec: GridSpec,
    backend: Backend | None = None,
    only: Sequence[int] | None = None,
    log: Callable[[str], None] | None = print,
    heartbeat_s: float | None = None,
) -> GridResult:
    """Runs the grid's trials that are not finished, then pools every finished trial.

    Arguments:
        spec: What to train and evaluate.
        backend: Where trials run (default :class:`~selfprior_mj.sweep.backends.LocalBackend`
            with one worker per core).
        only: Run just these model seeds (they must be in ``spec.model_seeds``); the report
            still pools every finished trial.
        log: Called with each progress line (``None``: silent).
        heartbeat_s: Every this many seconds, log the episodes each running trial has collected.

    Returns the :class:`GridResult`; ``grid.json`` is rewritten after every trial, so a killed
    grid command leaves the state of each trial behind. Raises ``ValueError`` when ``out``
    holds a grid of another training configuration, :class:`GridBusy` when another grid
    command is using ``out``.
    """
    backend = backend or LocalBackend()
    say = log or (lambda line: None)
    config = spec.config()
    selected = tuple(spec.model_seeds if only is None else (int(s) for s in only))
    unknown = sorted(set(selected) - set(spec.model_seeds))
    if unknown:
        raise ValueError(f"--only {unknown} not among the grid's model seeds {spec.model_seeds}")
    out = spec.out
    out.mkdir(parents=True, exist_ok=True)
    with _Lock(out):
        previous = _read_json(out / GRID_FILE)
        if previous is not None and "config" in previous:
            differences = _config_differences(previous["config"], config)
            if differences:
                raise ValueError(
                    f"{out} holds a grid of another training configuration "
                    f"({'; '.join(differences[:4])}{' ...' if len(differences) > 4 else ''}); "
                    "give it another --out, or the same --preset and --set as before"
                )
        earlier = {t["seed"]: TrialResult.from_dict(t) for t in (previous or {}).get("trials", [])}
        trials: dict[int, TrialResult] = {}
        queue = []
        for seed in spec.model_seeds:
            if trial_finished(spec, seed):
                meta = _read_json(spec.run_dir(seed) / TRIAL_EVAL) or {}
                trials[seed] = TrialResult(
                    seed,
                    "ok",
                    "skipped",
                    str(spec.run_dir(seed)),
                    episodes=meta.get("episodes_trained"),
                    updates=meta.get("updates"),
                    training_hours=meta.get("training_hours"),
                    **meta.get("summary", {}),
                    self_prior_gap=(
                        self_prior_gap(meta["self_prior_by_frame_type"])
                        if meta.get("self_prior_by_frame_type")
                        else None
                    ),
                )
            elif seed in selected:
                trials[seed] = TrialResult(seed, "running", run_dir=str(spec.run_dir(seed)))
                queue.append(seed)
            else:
                trials[seed] = earlier.get(seed) or TrialResult(
                    seed, "pending", run_dir=str(spec.run_dir(seed))
                )
                if trials[seed].status == "running":  # that grid command died with it
                    trials[seed].status = "killed"
        training = config.training
        say(
            f"grid {out}: {len(spec.model_seeds)} model seeds x {len(spec.env_seeds)} env seeds "
            f"= {spec.experiments} experiments (preset {spec.preset}"
            f"{', ' + ' '.join(spec.overrides) if spec.overrides else ''}; "
            f"{training.episodes} episodes each)"
        )
        finished = [s for s in spec.model_seeds if trials[s].action == "skipped"]
        if finished:
            say(f"  already finished, skipped: seeds {', '.join(map(str, finished))}")
        backend_info = backend.describe()
        say(
            f"  running {len(queue)} trial(s) on {backend_info['name']} "
            f"({', '.join(f'{k} {v}' for k, v in backend_info.items() if k != 'name')})"
            if queue
            else "  nothing to run"
        )
        started_at = time.time()

        def record(status: str = "running", report: dict | None = None) -> None:
            _write_json(
                out / GRID_FILE,
                {
                    "grid": "Fig. 8b: model seeds x env seeds, pooled by the Fig. 8 protocol",
                    "status": status,
                    "experiments": spec.experiments,
                    "preset": spec.preset,
                    "overrides": list(spec.overrides),
                    "config": _config_dict(config),
                    "model_seeds": list(spec.model_seeds),
                    "env_seeds": list(spec.env_seeds),
                    "protocol": dataclasses.asdict(spec.protocol),
                    "backend": backend_info,
                    "only": list(selected) if only is not None else None,
                    "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(started_at)),
                    "seconds": time.time() - started_at,
                    "summary": {
                        s: sum(t.status == s for t in trials.values())
                        for s in STATUSES
                        if any(t.status == s for t in trials.values())
                    },
                    "trials": [trials[s].to_dict() for s in spec.model_seeds],
                    "report": report,
                },
            )

        record()
        attempt = uuid.uuid4().hex
        threads = int(getattr(backend, "threads_per_trial", 1))
        stop = threading.Event()
        if heartbeat_s and queue:

            def beat() -> None:
                while not stop.wait(heartbeat_s):
                    running = [
                        s
                        for s in queue
                        if trials[s].status == "running" and _started(spec, s, attempt)
                    ]
                    if running:
                        say(
                            "  training: "
                            + ", ".join(
                                f"seed {s} {_episodes_done(spec.run_dir(s))}/{training.episodes}"
                                for s in running
                            )
                            + " episodes"
                        )

            threading.Thread(target=beat, daemon=True).start()
        done, total = 0, len(queue)
        try:
            while queue:
                tasks = [TrialTask(spec, s, attempt, threads) for s in queue]
                retry = []
                for task, outcome in backend.run(run_trial, tasks):
                    if isinstance(outcome, Lost):
                        if outcome.status == "killed" and not _started(spec, task.seed, attempt):
                            retry.append(task.seed)  # lost with a broken pool before it began
                            continue
                        outcome = TrialResult(
                            task.seed,
                            outcome.status,
                            run_dir=str(spec.run_dir(task.seed)),
                            error=outcome.error,
                        )
                    trials[task.seed] = outcome
                    done += 1
                    say(_line(done, total, outcome, spec))
                    record()
                if retry and len(retry) == len(queue):
                    for seed in retry:  # none of them began: do not try forever
                        trials[seed] = TrialResult(
                            seed,
                            "killed",
                            run_dir=str(spec.run_dir(seed)),
                            error="the backend lost it before it started (worker start-up failed?)",
                        )
                        done += 1
                        say(_line(done, total, trials[seed], spec))
                    retry = []
                queue = sorted(retry)
        except BaseException:
            for trial in trials.values():
                if trial.status == "running":
                    trial.status = "killed"
                    trial.error = "interrupted: the grid command stopped while it ran"
            record("interrupted")
            raise
        finally:
            stop.set()

        paths, result = {}, None
        pooled_runs, episodes, sources, geometry = [], [], {}, {}
        for seed in spec.model_seeds:
            if trials[seed].status != "ok":
                continue
            try:
                name, trial_episodes, meta = load_trial_evaluation(spec, seed)
            except (OSError, ValueError, KeyError) as err:
                trials[seed].status = "failed"
                trials[seed].error = (
                    f"its evaluation file cannot be read here ({type(err).__name__}: {err}); on "
                    "a cluster, --out must be on a filesystem every node shares"
                )
                say(f"  seed {seed}: {trials[seed].error}")
                continue
            pooled_runs.append(name)
            episodes.extend(trial_episodes)
            sources[name] = str(spec.run_dir(seed))
            geometry = geometry or meta.get("geometry", {})
        if pooled_runs:
            result = _pool(spec, config, pooled_runs, episodes, sources, geometry, say)
            from selfprior_mj.evaluation.report import write_outputs

            paths = write_outputs(result, out)
        else:
            say("  no finished trial yet: no pooled report")
        paths["grid"] = out / GRID_FILE
        record(
            "complete" if all(t.status == "ok" for t in trials.values()) else "incomplete",
            {key: path.name for key, path in paths.items() if key != "grid"} or None,
        )
    return GridResult(spec, [trials[s] for s in spec.model_seeds], result, paths)


def _pool(
    spec: GridSpec,
    config: configs.Config,
    runs: list[str],
    episodes: list,
    sources: dict[str, str],
    geometry: dict,
    say: Callable[[str], None],
) -> ProtocolResult:
    """The pooled protocol result: every finished trial's episodes (its agent and phantom)
    plus, if configured, the baselines run here on the same env seeds."""
    from selfprior_mj.evaluation.protocol import POLICIES, run_protocol
    from selfprior_mj.policy import babbler_policy

    protocol = dataclasses.replace(spec.protocol, task=spec.protocol.task or config.training.task)
    if protocol.baselines:
        say(f"  random and training-babbler baselines on {len(spec.env_seeds)} env seeds ...")
        baseline = run_protocol(
            {}, protocol, progress=False, babbler=babbler_policy(config.training)
        )
        episodes = episodes + baseline.episodes
        geometry = geometry or baseline.geometry
    # As evaluate_runs orders them: every run's agent, then every run's phantom, then baselines.
    episodes = sorted(episodes, key=lambda e: POLICIES.index(e.policy))
    say(
        f"  pooling {len(runs)} run(s) x {len(spec.env_seeds)} env seeds = "
        f"{len(runs) * len(spec.env_seeds)} of {spec.experiments} experiments"
    )
    return ProtocolResult(protocol, protocol.task, runs, episodes, geometry, sources)
