"""The one way the package writes JSON and arrays to disk.

:func:`to_json` makes a value plain JSON (tuples become lists, numpy scalars Python numbers, NaN
and infinities ``None``, paths strings, dictionary keys strings); :func:`write_json` and
:func:`write_npz` write through a hidden partial file and an atomic rename, so that a reader (a
resumed run, the next grid command, another node) sees the old file or the new one, never half
of one.

>>> to_json({"a": (1, float("nan")), 2: np.float32(0.5)})
{'a': [1, None], '2': 0.5}
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = [
    "encode_json",
    "load_json",
    "read_json",
    "to_json",
    "write_atomic",
    "write_json",
    "write_npz",
]


def to_json(value: object) -> Any:
    """``value`` as plain JSON (see the module docstring)."""
    if isinstance(value, dict):
        return {str(k): to_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def write_atomic(path: str | Path, write: Callable[[IO[bytes]], object]) -> None:
    """Writes ``path`` by ``write(stream)`` on a hidden partial file, flushed to disk, then an
    atomic rename: a crash leaves the old file or the new one, never a torn one."""
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial")
    with partial.open("wb") as stream:
        write(stream)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(partial, path)


def encode_json(value: object) -> bytes:
    """``to_json(value)`` as indented UTF-8 JSON with a final newline."""
    return (json.dumps(to_json(value), indent=2) + "\n").encode()


def write_json(path: str | Path, value: object) -> None:
    """Writes :func:`encode_json` of ``value``, atomically."""
    encoded = encode_json(value)
    write_atomic(path, lambda stream: stream.write(encoded))


def write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """Writes compressed arrays, atomically."""
    write_atomic(path, lambda stream: np.savez_compressed(stream, **arrays))


def load_json(path: str | Path) -> Any:
    """The JSON in ``path``; raises ``OSError`` or ``ValueError`` if there is none."""
    return json.loads(Path(path).read_text())


def read_json(path: str | Path) -> Any:
    """The JSON in ``path``, or ``None`` when it is missing or unreadable."""
    try:
        return load_json(path)
    except (OSError, ValueError):
        return None
