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


def cpu_from_cpuinfo(text: str) -> tuple[str, str]:
    r"""The first CPU's model name and widest vector instructions (``avx512f``, ``avx2``,
    ``sse4_2`` or ``unknown``) from the text of ``/proc/cpuinfo``.

    >>> cpu_from_cpuinfo("model name\t: AMD EPYC\nflags\t\t: fpu sse4_2 avx2 avx512f\n")
    ('AMD EPYC', 'avx512f')
    """
    lines = text.splitlines()
    field = lambda name: next(
        (ln.split(":", 1)[1] for ln in lines if ln.split(":", 1)[0].strip() == name), ""
    )
    flags = set(field("flags").split())
    simd = next((name for name in ("avx512f", "avx2", "sse4_2") if name in flags), "unknown")
    return field("model name").strip(), simd


def machine() -> dict:
    """The machine's CPU model, core count and widest vector instructions: what a measured time
    needs beside it, and what a bit-for-bit rerun does (kernels for AVX-512 and for AVX2 round
    differently, and a virtual machine may name its CPU only by vendor).

    The model and flags are read from ``/proc/cpuinfo`` (Linux), else ``platform.processor()``
    and no flags; the cores are those this process may run on (``os.sched_getaffinity`` where
    there is one).

    >>> sorted(machine())
    ['cores', 'cpu', 'simd']
    """
    try:
        with open("/proc/cpuinfo") as info:
            cpu, simd = cpu_from_cpuinfo(info.read())
    except OSError:
        cpu, simd = "", "unknown"
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return {"cpu": cpu or platform.processor() or "unknown", "cores": cores, "simd": simd}


def describe_machine() -> str:
    """:func:`machine` in words, e.g. ``"2 cores, Intel(R) Xeon(R) ... (avx512f)"``."""
    m = machine()
    return f"{m['cores']} cores, {m['cpu']} ({m['simd']})"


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
