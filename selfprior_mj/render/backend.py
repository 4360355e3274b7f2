r"""Choosing MuJoCo's offscreen OpenGL backend (``MUJOCO_GL``) on a headless machine.

MuJoCo binds its GL backend when ``mujoco`` is first imported, from the environment variable
``MUJOCO_GL``. Importing :mod:`selfprior_mj` first calls :func:`configure`: when ``MUJOCO_GL`` is
unset, it picks the first of ``egl``, ``osmesa`` whose system library loads (a dlopen, no
rendering), and sets ``MUJOCO_GL`` and ``PYOPENGL_PLATFORM`` accordingly. A user's own setting is
never overridden. Whether a backend really renders is checked by :func:`probe` (a one-frame render
in a subprocess), which ``selfprior-mj doctor`` runs for every backend.

When rendering fails, :func:`renderer` raises :class:`RenderingUnavailable` with what to install.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
from dataclasses import dataclass

__all__ = [
    "BACKENDS",
    "DEBIAN_PACKAGES",
    "ProbeResult",
    "RenderingUnavailable",
    "configure",
    "probe",
    "renderer",
]

BACKENDS = ("egl", "osmesa")
"""Headless backends, in order of preference (EGL is faster where a GPU driver exists)."""

DEBIAN_PACKAGES = {"egl": ("libegl1", "libgl1"), "osmesa": ("libosmesa6", "libgl1")}
"""Debian/Ubuntu packages that provide each backend's libraries."""

_LIBRARIES = {"egl": ("libEGL.so.1", "libEGL.so"), "osmesa": ("libOSMesa.so.8", "libOSMesa.so")}


class RenderingUnavailable(RuntimeError):
    """No offscreen OpenGL context could be made; the message says what to install or set."""


def _library_loads(backend: str) -> bool:
    for name in _LIBRARIES[backend]:
        try:
            ctypes.CDLL(name)
        except OSError:
            continue
        return True
    return False


def configure() -> str | None:
    """Sets ``MUJOCO_GL`` to a headless backend if it is unset; returns the backend in use.

    Does nothing once ``mujoco`` is imported (the choice is then fixed) or when the variable is
    already set. Returns ``None`` when neither backend's library is present.
    """
    current = os.environ.get("MUJOCO_GL")
    if current or "mujoco" in sys.modules:
        return current or None
    for backend in BACKENDS:
        if _library_loads(backend):
            os.environ["MUJOCO_GL"] = backend
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
            return backend
    return None


def install_hint() -> str:
    """One sentence on what to install, for error messages."""
    packages = sorted({p for ps in DEBIAN_PACKAGES.values() for p in ps})
    return (
        "Offscreen rendering needs EGL or OSMesa. On Debian/Ubuntu: "
        f"`sudo apt-get install {' '.join(packages)}`, then set MUJOCO_GL=egl or MUJOCO_GL=osmesa "
        "before Python starts. `selfprior-mj doctor` reports which backends work."
    )


_PROBE = """
import mujoco
model = mujoco.MjModel.from_xml_string(
    '<mujoco><worldbody><light pos="0 0 1"/><geom type="sphere" size=".1"/></worldbody></mujoco>')
data = mujoco.MjData(model)
mujoco.mj_forward(model, data)
with mujoco.Renderer(model, 32, 32) as renderer:
    renderer.update_scene(data)
    assert renderer.render().mean() > 0, "rendered a black frame"
"""


@dataclass(frozen=True)
class ProbeResult:
    """Outcome of rendering one frame with a backend."""

    backend: str
    works: bool
    detail: str


def probe(backend: str, timeout: float = 120.0) -> ProbeResult:
    """Renders one small frame with ``MUJOCO_GL=backend`` in a fresh subprocess."""
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    try:
        done = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=env,
            check=False,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        return ProbeResult(backend, False, f"timed out after {timeout:.0f} s")
    if done.returncode == 0:
        return ProbeResult(backend, True, "renders")
    lines = [line for line in done.stderr.strip().splitlines() if line.strip()]
    return ProbeResult(backend, False, lines[-1] if lines else f"exit code {done.returncode}")


def renderer(model: object, height: int, width: int) -> object:
    """A ``mujoco.Renderer``, or :class:`RenderingUnavailable` saying how to get one."""
    import mujoco

    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as err:  # GL failures surface as many exception types
        chosen = os.environ.get("MUJOCO_GL", "<unset>")
        hint = install_hint()
        if chosen == "<unset>":
            hint = (
                "MUJOCO_GL was unset when mujoco was imported (import selfprior_mj first, or set "
                "it yourself). " + hint
            )
        raise RenderingUnavailable(
            f"could not create an offscreen OpenGL context with MUJOCO_GL={chosen}: "
            f"{type(err).__name__}: {err}. {hint}"
        ) from err
