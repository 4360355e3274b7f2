"""MJCF bodies of selfprior-mj (installed as ``selfprior_mj.assets``).

``infant.xml`` is the paper's body (§4.2, Fig. 7); ``infant_arm5.xml`` gives the same torso and
tactile forearm a 5-joint right arm. Shared pieces live in ``common/``. See ``README.md`` here for
what a body must define.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["BODIES", "path"]

BODIES = ("infant.xml", "infant_arm5.xml", "infant_whole.xml")


def path(name: str) -> str:
    """Absolute path of a body file shipped with the package, e.g. ``path("infant.xml")``."""
    file = resources.files(__name__) / name
    if not file.is_file():
        available = sorted(
            p.name for p in resources.files(__name__).iterdir() if p.suffix == ".xml"
        )
        raise FileNotFoundError(f"no body {name!r} in selfprior_mj.assets; available: {available}")
    return str(Path(str(file)))
