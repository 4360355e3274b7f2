r"""What every run records about itself: versions, git commit, machine, time."""

from __future__ import annotations

import datetime
import importlib.metadata
import platform
import subprocess
import sys
from pathlib import Path

__all__ = ["git_commit", "run_record"]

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
        "versions": versions,
        "git": git_commit(),
    }
