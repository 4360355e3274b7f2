r"""Where the trials of a seed grid run: processes on this machine, or Ray.

A backend takes a picklable, module-level function and a list of picklable items and yields
``(item, outcome)`` pairs in the order the trials finish. ``outcome`` is what the function
returned, or a :class:`Lost` when the trial never returned: its process was killed (out of
memory, ``kill -9``, Ctrl-C), it crashed, or the backend could not run it. Neither backend
schedules anything itself: the executor or Ray does.

- :class:`LocalBackend` (the default): :class:`concurrent.futures.ProcessPoolExecutor` with the
  ``spawn`` start method (nothing of the parent's torch or MuJoCo state is forked), ``workers``
  processes (by default one per core), each with ``torch.set_num_threads(1)``. When one worker
  process dies, ``ProcessPoolExecutor`` breaks and terminates every trial then running; those and
  the ones still queued come back as :class:`Lost` (the caller decides what to run again).
- :class:`RayBackend`: one ``ray.remote`` task per trial on a local Ray instance (started here
  unless one is already initialised in this process, and shut down afterwards) or, with
  ``address``, on a running cluster (``ray start --head`` on one node, ``ray start --address``
  on the others). Tasks have ``max_retries=0``, so a killed trial is reported rather than
  silently run again; a dead worker takes down only its own trial.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Protocol

__all__ = [
    "RAY_INSTALL_HINT",
    "Backend",
    "BackendUnavailable",
    "LocalBackend",
    "Lost",
    "RayBackend",
    "import_ray",
    "make_backend",
]

RAY_INSTALL_HINT = (
    'the ray backend needs Ray: pip install "selfprior-mj[ray]" (or pip install "ray>=2.9") '
    "into this environment, and on every node of a cluster"
)


class BackendUnavailable(RuntimeError):
    """The requested backend cannot run here (e.g. Ray is not installed); says what to do."""


@dataclass(frozen=True)
class Lost:
    """A trial that did not return: ``status`` is ``killed`` (its process died or was
    cancelled) or ``failed`` (the backend could not run or unpickle it); ``error`` says why."""

    status: str
    error: str


class Backend(Protocol):
    """What runs the trials: ``run(fn, items)`` yields ``(item, fn(item) or Lost)`` as trials
    finish; ``describe()`` is a JSON-able record of the backend for ``grid.json``."""

    name: str

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[Any, Any]]:
        """Runs ``fn`` on every item; yields ``(item, outcome)`` in completion order."""
        ...

    def describe(self) -> dict:
        """The backend's settings, for the report."""
        ...


def _init_worker() -> None:
    """Initialiser of every local worker process: one torch thread (the trials share cores)."""
    import torch

    torch.set_num_threads(1)


class LocalBackend:
    """Trials in ``workers`` spawned processes of this machine (default: one per core).

    Example:
        >>> LocalBackend(workers=2).describe()
        {'name': 'local', 'workers': 2, 'start_method': 'spawn'}
    """

    name = "local"
    threads_per_trial = 1

    def __init__(self, workers: int | None = None) -> None:
        if workers is not None and workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self.workers = workers or os.cpu_count() or 1

    def describe(self) -> dict:
        return {"name": self.name, "workers": self.workers, "start_method": "spawn"}

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[Any, Any]]:
        if not items:
            return
        pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(items)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
        )
        futures = {pool.submit(fn, item): item for item in items}
        try:
            for future in as_completed(futures):
                item = futures[future]
                try:
                    outcome = future.result()
                except BrokenProcessPool:
                    outcome = Lost(
                        "killed",
                        "a worker process died (killed, out of memory or crashed) while this "
                        "trial was running or queued; ProcessPoolExecutor then stops every "
                        "trial it is running",
                    )
                except Exception as err:  # noqa: BLE001 - unpickling or pool errors, reported
                    outcome = Lost("failed", f"{type(err).__name__}: {err}")
                yield item, outcome
        finally:
            # Normal end: every future is done, and the workers exit while the caller goes on
            # (the interpreter joins them before it exits). Ctrl-C or an abandoned generator:
            # the queue is dropped; running workers got the same interrupt.
            pool.shutdown(wait=False, cancel_futures=True)


def import_ray():
    """The ``ray`` module, or :class:`BackendUnavailable` saying how to install it."""
    try:
        import ray
    except ImportError as err:
        raise BackendUnavailable(f"{RAY_INSTALL_HINT} ({err})") from None
    return ray


class RayBackend:
    """Trials as ``ray.remote`` tasks, on a local Ray instance or the cluster at ``address``.

    Arguments:
        address: A running cluster (``auto``, ``ray://host:10001`` or ``host:6379``); ``None``
            starts a local instance (or uses the one already initialised in this process).
        workers: CPUs of a local instance Ray starts here (default: all); ignored for a
            cluster, whose size is its own.
        cpus_per_trial: CPUs Ray reserves for each trial (also its torch threads).
        gpus_per_trial: GPUs Ray reserves for each trial (for ``training.device=cuda``).
    """

    name = "ray"

    def __init__(
        self,
        address: str | None = None,
        workers: int | None = None,
        cpus_per_trial: float = 1.0,
        gpus_per_trial: float = 0.0,
    ) -> None:
        import_ray()
        if cpus_per_trial <= 0 or gpus_per_trial < 0:
            raise ValueError("cpus_per_trial must be positive and gpus_per_trial not negative")
        if workers is not None and workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self.address = address
        self.workers = workers
        self.cpus_per_trial = cpus_per_trial
        self.gpus_per_trial = gpus_per_trial
        self.threads_per_trial = max(1, int(cpus_per_trial))

    def describe(self) -> dict:
        return {
            "name": self.name,
            "address": self.address or "local instance",
            "cpus": None if self.address else (self.workers or os.cpu_count()),
            "cpus_per_trial": self.cpus_per_trial,
            "gpus_per_trial": self.gpus_per_trial,
        }

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[Any, Any]]:
        if not items:
            return
        ray = import_ray()
        started_here = not ray.is_initialized()
        if started_here:
            if self.address:
                ray.init(address=self.address)
            else:
                ray.init(num_cpus=self.workers, include_dashboard=False)
        task = ray.remote(
            num_cpus=self.cpus_per_trial, num_gpus=self.gpus_per_trial, max_retries=0
        )(fn)
        refs = {task.remote(item): item for item in items}
        try:
            while refs:
                done, _ = ray.wait(list(refs), num_returns=1)
                for ref in done:
                    item = refs.pop(ref)
                    try:
                        outcome = ray.get(ref)
                    except ray.exceptions.RayTaskError as err:
                        cause = err.cause if err.cause is not None else err
                        outcome = Lost("failed", f"{type(cause).__name__}: {cause}")
                    except ray.exceptions.RayError as err:
                        # WorkerCrashedError, NodeDiedError, TaskCancelledError, OOM kills ...
                        first = str(err).strip().splitlines()[0] if str(err).strip() else ""
                        outcome = Lost("killed", f"{type(err).__name__}: {first}")
                    yield item, outcome
        finally:
            for ref in refs:
                ray.cancel(ref, force=True)
            if started_here:
                ray.shutdown()


def make_backend(
    name: str,
    workers: int | None = None,
    address: str | None = None,
    cpus_per_trial: float = 1.0,
    gpus_per_trial: float = 0.0,
) -> Backend:
    """A backend by name (``local`` or ``ray``); ``address`` only makes sense for ``ray``."""
    if name == "local":
        if address:
            raise ValueError("--address needs --backend ray (the local backend uses this machine)")
        if gpus_per_trial:
            raise ValueError("--gpus-per-trial needs --backend ray")
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(address, workers, cpus_per_trial, gpus_per_trial)
    raise ValueError(f"unknown backend {name!r}; backends: local, ray")
