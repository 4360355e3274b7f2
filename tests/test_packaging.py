"""A plain (non-editable) install carries the MJCF bodies and the tasks inside the package."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

from selfprior_mj import assets

ROOT = Path(__file__).resolve().parents[1]


def test_every_body_file_resolves_and_loads() -> None:
    from selfprior_mj import tasks

    for body in assets.BODIES:
        assert Path(assets.path(body)).is_file()
        tasks.make_physics(body)


def test_the_wheel_contains_bodies_shared_parts_and_tasks(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(ROOT)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    (wheel,) = tmp_path.glob("selfprior_mj-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {f"selfprior_mj/assets/{body}" for body in assets.BODIES} | {
        "selfprior_mj/assets/common/scene.xml",
        "selfprior_mj/assets/common/torso_left_arm.xml",
        "selfprior_mj/assets/common/tactile.xml",
        "selfprior_mj/tasks/__init__.py",
        "selfprior_mj/tasks/sticker_reach.py",
    }
    # ... and every module of the library, so a plain `pip install .` has the whole agent.
    package = ROOT / "selfprior_mj"
    expected |= {f"selfprior_mj/{p.relative_to(package)}" for p in package.rglob("*.py")}
    assert expected <= names, sorted(expected - names)
    assert not any(name.startswith(("tasks/", "assets/")) for name in names)
