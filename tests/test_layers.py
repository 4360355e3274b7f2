"""The package's layers only point down: no import cycle, counting imports inside
functions, and every unit in the layer order of ``scripts/check_layers.py``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "check_layers.py"


def test_every_import_points_down_the_layers() -> None:
    done = subprocess.run(
        [sys.executable, str(SCRIPT)], check=False, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert "no import cycle" in done.stdout


def test_the_check_names_an_import_that_points_up(tmp_path, monkeypatch) -> None:
    """The checker fails on a package whose lower layer imports a higher one."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("check_layers", SCRIPT)
    check = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(check)
    package = tmp_path / "selfprior_mj"
    for unit, source in {
        "config": "def f():\n    from selfprior_mj.training import x\n",
        "training": "from selfprior_mj.config import y\n",
    }.items():
        (package / unit).mkdir(parents=True)
        (package / unit / "__init__.py").write_text(source)
    (package / "__init__.py").write_text("")
    monkeypatch.setattr(check, "SOURCES", {"selfprior_mj": package})
    assert check.main() == 1
