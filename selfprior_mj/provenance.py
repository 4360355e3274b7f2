r"""What every run records about itself: versions, git commit, machine, time."""

from __future__ import annotations

import datetime
import importlib.metadata
import os
import platform
import subprocess
import sys
from pathlib import Path

__all__ = ["describe_machine", "git_commit", "machine", "run_record"]

_PACKAGES = ("selfprior-mj", "numpy", "mujoco", "dm-control", "torch", "zuko", "matplotlib")


def git_commit(root: str | Path | None = None) -> dict:
    """The source tree's commit and whether it had uncommitted changes (``None`` outside git)."""
    root = Path(root or Path(__file__).resolve().parents[1])

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", "-C", str(root), *args],
                capture_output=True,
                text=True,
                timeout=10,
                check=False,
            )
        except (OSError, subprocess.TimeoutExpired):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if commit is None:
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": bool(git("status", "--porcelain", "--untracked-files=no"))}


def machine() -> dict:
    """The machine's CPU model and core count: what a measured time needs beside it.

    The model is read from ``/proc/cpuinfo`` (Linux), else ``platform.processor()``; the cores
    are those this process may run on (``os.sched_getaffinity`` where there is one).

    >>> sorted(machine())
    ['cores', 'cpu']
    """
    cpu = ""
    try:
        with open("/proc/cpuinfo") as info:
            cpu = next(
                (ln.split(":", 1)[1].strip() for ln in info if ln.startswith("model name")), ""
            )
    except OSError:
        pass
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return {"cpu": cpu or platform.processor() or "unknown", "cores": cores}


def describe_machine() -> str:
    """:func:`machine` in words, e.g. ``"2 cores, Intel(R) Xeon(R) ..."``."""
    m = machine()
    return f"{m['cores']} cores, {m['cpu']}"


def run_record(command: list[str] | None = None) -> dict:
    """Versions of the stack, the git commit, the command line, the machine and the time."""
    versions = {}
    for package in _PACKAGES:
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            versions[package] = None
    return {
        "command": list(sys.argv if command is None else command),
        "started": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": machine(),
        "versions": versions,
        "git": git_commit(),
    }
