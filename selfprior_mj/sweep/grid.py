r"""The seed grid: run every trial that is not finished, then pool every finished one.

The paper's Fig. 8b pools 64 experiments = 8 model seeds x 8 env seeds. :func:`run_grid` runs
such a grid (a :class:`~selfprior_mj.sweep.spec.GridSpec`): one trial per model seed
(:mod:`selfprior_mj.sweep.trial`), in parallel on a backend (:mod:`selfprior_mj.sweep.backends`):
spawned processes of this machine by default, or Ray tasks on a local Ray instance or a cluster.
The results are then pooled, whichever backend ran them: the agent's episodes of every finished
trial and the random baseline on the same env seeds go through
:func:`~selfprior_mj.evaluation.report.write_outputs` (``eval.json``, ``episodes.csv``,
``traces.npz``, the figures), and ``grid.json`` records every trial's status
(:mod:`selfprior_mj.sweep.store` has the folder's layout).

Trials are keyed by model seed and every rerun of the same command picks up where the last one
stopped: finished trials are skipped, the others resume or start (:mod:`selfprior_mj.sweep.trial`
says how). ``only`` runs a subset (e.g. the one trial that failed) and still pools every
finished trial. A failed trial (it raised) or a killed one (its process died) is reported with
its seed, status and error and does not stop the others; a trial the backend lost before it
began is run again. ``grid.json`` is rewritten after every trial, so a killed grid command
leaves the state of each trial behind.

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
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from selfprior_mj import config as configs
from selfprior_mj.evaluation.protocol import ProtocolResult
from selfprior_mj.sweep.backends import Backend, LocalBackend, Lost
from selfprior_mj.sweep.spec import GridSpec, parse_seeds
from selfprior_mj.sweep.store import (
    GRID_FILE,
    TRIAL_STATUS,
    GridBusy,
    GridLock,
    config_dict,
    config_differences,
    load_trial_evaluation,
    read_json,
    write_json,
)
from selfprior_mj.sweep.trial import (
    STATUSES,
    TrialResult,
    TrialTask,
    run_trial,
    self_prior_gap,
    skipped_trial,
    trial_finished,
)

# run_grid and GridResult are this module's; the others are spec's, store's and trial's, and
# stay importable from here for the code that imports a grid's names from this module.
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

Say = Callable[[str], None]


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


def run_grid(
    spec: GridSpec,
    backend: Backend | None = None,
    only: Sequence[int] | None = None,
    log: Say | None = print,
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
    with GridLock(out):
        previous = read_json(out / GRID_FILE)
        _check_same_config(out, previous, config)
        trials, queue = _first_trials(spec, selected, previous)
        backend_info = backend.describe()
        _say_plan(spec, config, trials, queue, backend_info, say)
        started_at = time.time()

        def record(status: str = "running", report: dict | None = None) -> None:
            ran = selected if only is not None else None
            state = _grid_state(spec, config, trials, backend_info, ran, started_at, status)
            write_json(out / GRID_FILE, state | {"report": report})

        record()
        attempt = uuid.uuid4().hex
        threads = int(getattr(backend, "threads_per_trial", 1))
        stop = threading.Event()
        if heartbeat_s and queue:
            beat = (spec, config, trials, queue, attempt, heartbeat_s, stop, say)
            threading.Thread(target=_heartbeat, args=beat, daemon=True).start()
        try:
            _run_queue(spec, backend, trials, queue, attempt, threads, say, record)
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
        pooled_runs, episodes, sources, geometry = _finished_evaluations(spec, trials, say)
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


# -- before the trials ------------------------------------------------------------------------


def _check_same_config(out: Path, previous: dict | None, config: configs.Config) -> None:
    """``ValueError`` when ``out`` holds a grid of another training configuration."""
    if previous is None or "config" not in previous:
        return
    differences = config_differences(previous["config"], config)
    if differences:
        raise ValueError(
            f"{out} holds a grid of another training configuration "
            f"({'; '.join(differences[:4])}{' ...' if len(differences) > 4 else ''}); "
            "give it another --out, or the same --preset and --set as before"
        )


def _first_trials(
    spec: GridSpec, selected: tuple[int, ...], previous: dict | None
) -> tuple[dict[int, TrialResult], list[int]]:
    """Every trial as this call finds it (finished: skipped; selected: running; the others
    as the last grid command left them), and the model seeds to run, in the grid's order."""
    earlier = {t["seed"]: TrialResult.from_dict(t) for t in (previous or {}).get("trials", [])}
    trials: dict[int, TrialResult] = {}
    queue = []
    for seed in spec.model_seeds:
        if trial_finished(spec, seed):
            trials[seed] = skipped_trial(spec, seed)
        elif seed in selected:
            trials[seed] = TrialResult(seed, "running", run_dir=str(spec.run_dir(seed)))
            queue.append(seed)
        else:
            trials[seed] = earlier.get(seed) or TrialResult(
                seed, "pending", run_dir=str(spec.run_dir(seed))
            )
            if trials[seed].status == "running":  # that grid command died with it
                trials[seed].status = "killed"
    return trials, queue


def _say_plan(
    spec: GridSpec,
    config: configs.Config,
    trials: dict[int, TrialResult],
    queue: list[int],
    backend_info: dict,
    say: Say,
) -> None:
    say(
        f"grid {spec.out}: {len(spec.model_seeds)} model seeds x {len(spec.env_seeds)} env "
        f"seeds = {spec.experiments} experiments (preset {spec.preset}"
        f"{', ' + ' '.join(spec.overrides) if spec.overrides else ''}; "
        f"{config.training.episodes} episodes each)"
    )
    finished = [s for s in spec.model_seeds if trials[s].action == "skipped"]
    if finished:
        say(f"  already finished, skipped: seeds {', '.join(map(str, finished))}")
    say(
        f"  running {len(queue)} trial(s) on {backend_info['name']} "
        f"({', '.join(f'{k} {v}' for k, v in backend_info.items() if k != 'name')})"
        if queue
        else "  nothing to run"
    )


def _grid_state(
    spec: GridSpec,
    config: configs.Config,
    trials: dict[int, TrialResult],
    backend_info: dict,
    only: tuple[int, ...] | None,
    started_at: float,
    status: str,
) -> dict:
    """``grid.json`` but its ``report``: the spec, the backend and every trial."""
    return {
        "grid": "Fig. 8b: model seeds x env seeds, pooled by the Fig. 8 protocol",
        "status": status,
        "experiments": spec.experiments,
        "preset": spec.preset,
        "overrides": list(spec.overrides),
        "config": config_dict(config),
        "model_seeds": list(spec.model_seeds),
        "env_seeds": list(spec.env_seeds),
        "protocol": dataclasses.asdict(spec.protocol),
        "backend": backend_info,
        "only": list(only) if only is not None else None,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(started_at)),
        "seconds": time.time() - started_at,
        "summary": {
            s: sum(t.status == s for t in trials.values())
            for s in STATUSES
            if any(t.status == s for t in trials.values())
        },
        "trials": [trials[s].to_dict() for s in spec.model_seeds],
    }


# -- while they run ---------------------------------------------------------------------------


def _run_queue(
    spec: GridSpec,
    backend: Backend,
    trials: dict[int, TrialResult],
    queue: list[int],
    attempt: str,
    threads: int,
    say: Say,
    record: Callable[[], None],
) -> None:
    """Runs the queued trials on ``backend`` until each has an outcome, recording each as it
    comes; trials lost before they began run again. ``queue`` is emptied in place."""
    done, total = 0, len(queue)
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
        queue[:] = sorted(retry)


def _heartbeat(
    spec: GridSpec,
    config: configs.Config,
    trials: dict[int, TrialResult],
    queue: list[int],
    attempt: str,
    every_s: float,
    stop: threading.Event,
    say: Say,
) -> None:
    """Every ``every_s`` seconds until ``stop``, the episodes each running trial has collected."""
    while not stop.wait(every_s):
        running = [
            s for s in list(queue) if trials[s].status == "running" and _started(spec, s, attempt)
        ]
        if running:
            say(
                "  training: "
                + ", ".join(
                    f"seed {s} {_episodes_done(spec.run_dir(s))}/{config.training.episodes}"
                    for s in running
                )
                + " episodes"
            )


def _started(spec: GridSpec, seed: int, attempt: str) -> bool:
    """Whether this grid call's attempt at ``seed`` began (its ``trial.json`` says so)."""
    status = read_json(spec.run_dir(seed) / TRIAL_STATUS) or {}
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


# -- after them -------------------------------------------------------------------------------


def _finished_evaluations(
    spec: GridSpec, trials: dict[int, TrialResult], say: Say
) -> tuple[list[str], list, dict[str, str], dict]:
    """The run names, episodes, run directories and geometry of every finished trial whose
    evaluation this machine can read; a trial whose file it cannot read is failed here."""
    runs, episodes, sources, geometry = [], [], {}, {}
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
        runs.append(name)
        episodes.extend(trial_episodes)
        sources[name] = str(spec.run_dir(seed))
        geometry = geometry or meta.get("geometry", {})
    return runs, episodes, sources, geometry


def _pool(
    spec: GridSpec,
    config: configs.Config,
    runs: list[str],
    episodes: list,
    sources: dict[str, str],
    geometry: dict,
    say: Say,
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
