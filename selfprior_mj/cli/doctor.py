"""``selfprior-mj doctor``: versions, the chosen ``MUJOCO_GL``, and which offscreen backends
render."""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import platform

from selfprior_mj.provenance import describe_machine
from selfprior_mj.render import backend

__all__ = ["doctor"]


_PACKAGES = ("selfprior-mj", "mujoco", "dm-control", "numpy", "torch", "zuko", "imageio")


def _version(package: str) -> str:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def doctor(args: argparse.Namespace) -> int:
    """Prints what rendering and the stack need; exit code 1 when no backend renders."""
    print(f"python {platform.python_version()} on {platform.platform()}")
    print(f"machine: {describe_machine()}")
    for package in _PACKAGES:
        print(f"  {package:<13} {_version(package)}")
    try:
        import imageio_ffmpeg

        print(f"  ffmpeg        {imageio_ffmpeg.get_ffmpeg_exe()}")
    except Exception as err:  # noqa: BLE001 - report, do not fail the report
        print(f"  ffmpeg        unavailable ({err}): MP4 videos will fail, GIF still works")
    print(f"MUJOCO_GL = {os.environ.get('MUJOCO_GL', '<unset>')} (chosen for this process)")
    working = []
    for name in backend.BACKENDS:
        result = backend.probe(name)
        status = "works" if result.works else f"fails: {result.detail}"
        print(f"  {name:<7} {status}")
        if result.works:
            working.append(name)
        else:
            print(f"          packages: {' '.join(backend.DEBIAN_PACKAGES[name])}")
    if not working:
        print(backend.install_hint())
        return 1
    print(f"offscreen rendering works with: {', '.join(working)}")
    return 0
