"""Seed grids (selfprior_mj.sweep): M model seeds x N env seeds, as the paper's Fig. 8b pools 64
experiments = 8 model seeds x 8 env seeds, here on the debug preset at 2 x 2 with 30-step
evaluation episodes. Trials run in spawned processes (the local backend) or as Ray tasks, and
pool into one Fig. 8 report; a failed or killed trial is reported by seed and rerun alone."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

import pytest
import torch

from selfprior_mj.cli import main
from selfprior_mj.config import apply_overrides, preset
from selfprior_mj.evaluation.protocol import ProtocolConfig, evaluate_runs
from selfprior_mj.probes.diagnostics import FRAME_TYPES
from selfprior_mj.sweep import GridSpec, LocalBackend, Lost, run_grid
from selfprior_mj.sweep.trial import self_prior_gap
from selfprior_mj.training import train

TINY = ("training.episodes=2",)
"""Two debug episodes (one batch of 2 environments, then 2 updates): a trial in about a second."""
PROTOCOL = ProtocolConfig(seeds=(0, 1), attach_step=5, episode_length=30, reach_window=25)
CLI_PROTOCOL = ["--env-seeds", "2", "--attach-step", "5", "--episode-length", "30"]


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """The trials use one torch thread each; so does this process's own training here."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _spec(out: Path, seeds: tuple[int, ...] = (0, 1), overrides=TINY) -> GridSpec:
    return GridSpec(out, "debug", overrides, seeds, PROTOCOL)


def _grid_json(out: Path) -> dict:
    return json.loads((out / "grid.json").read_text())


def _trials(out: Path) -> dict[int, dict]:
    return {t["seed"]: t for t in _grid_json(out)["trials"]}


def _rows(out: Path) -> list[dict]:
    return list(csv.DictReader((out / "episodes.csv").open()))


@pytest.fixture(scope="module")
def grid(tmp_path_factory) -> tuple[Path, int, str]:
    """``selfprior-mj grid`` on the debug preset: 2 model seeds x 2 env seeds, 2 workers."""
    out = tmp_path_factory.mktemp("grid") / "debug-2x2"
    argv = ["grid", "--preset", "debug", "--set", TINY[0], "--model-seeds", "0-1", *CLI_PROTOCOL]
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main([*argv, "--out", str(out), "--workers", "2"])
    return out, code, printed.getvalue()


def test_a_grid_trains_each_seed_and_pools_one_report(grid) -> None:
    out, code, printed = grid
    assert code == 0, printed
    assert "2 model seeds x 2 env seeds = 4 experiments" in printed
    assert "[1/2] seed" in printed and "[2/2] seed" in printed and "pooled 2 run(s)" in printed
    state = _grid_json(out)
    assert state["status"] == "complete" and state["backend"]["name"] == "local"
    assert state["model_seeds"] == [0, 1] and state["env_seeds"] == [0, 1]
    for seed, trial in _trials(out).items():
        assert trial["status"] == "ok" and trial["action"] == "trained", trial
        assert trial["episodes"] == 2 and trial["evaluated"] == 2 and trial["error"] is None
        assert Path(trial["run_dir"]) == out / "runs" / f"debug-seed{seed}"
        # Each trial says how surprising its self-prior finds the sticker (train.py's diagnostic).
        meta = json.loads((Path(trial["run_dir"]) / "trial_eval.json").read_text())
        assert set(meta["self_prior_by_frame_type"]) == set(FRAME_TYPES)
        assert trial["self_prior_gap"] == pytest.approx(
            self_prior_gap(meta["self_prior_by_frame_type"])
        )
        assert f"seed {seed}: ok" in printed and "nats below clean ones" in printed
    report = json.loads((out / "eval.json").read_text())
    assert set(report["per_run"]) == {"debug-seed0", "debug-seed1"}
    assert report["aggregates"]["agent"]["episodes"] == 4
    assert report["aggregates"]["random"]["episodes"] == 2
    assert report["aggregates"]["babbler"]["episodes"] == 2
    runs = [(run, seed) for run in ("debug-seed0", "debug-seed1") for seed in "01"]
    assert [(r["policy"], r["run"], r["seed"]) for r in _rows(out)] == [
        *(("agent", run, seed) for run, seed in runs),
        *(("phantom", run, seed) for run, seed in runs),
        ("random", "", "0"),
        ("random", "", "1"),
        ("babbler", "", "0"),
        ("babbler", "", "1"),
    ]
    for name in (
        "traces.npz",
        "table.md",
        "fig8a_tactile.png",
        "fig8b_efe.png",
        "removal_times.png",
        "time_to_touch.png",
    ):
        assert (out / name).is_file(), name
    # The pooled episodes are what `selfprior-mj evaluate` gives for the same runs.
    runs = [out / "runs" / "debug-seed0", out / "runs" / "debug-seed1"]
    direct = evaluate_runs(runs, PROTOCOL, progress=False)
    pooled = [
        {k: v for k, v in e.items() if k not in ("policy", "run")} for e in report["episodes"]
    ]
    direct_episodes = direct.of("agent") + direct.of("phantom")
    assert pooled[:8] == [json.loads(json.dumps(e.metrics)) for e in direct_episodes]


def test_the_self_prior_gap_weights_each_frame_type_by_its_frames() -> None:
    rows = {key: {"log_prob": float("nan"), "frames": 0} for key in FRAME_TYPES}
    rows |= {
        "clean/no_touch": {"log_prob": 10.0, "frames": 3},
        "clean/touch": {"log_prob": 2.0, "frames": 1},
        "sticker/no_touch": {"log_prob": -20.0, "frames": 1},
        "sticker/touch_elsewhere": {"log_prob": -40.0, "frames": 1},
        "sticker/hidden": {"log_prob": 99.0, "frames": 5},  # neither side of the gap
    }
    assert self_prior_gap(rows) == pytest.approx((30 + 2) / 4 - (-60) / 2)


@pytest.fixture(scope="module")
def broken_grid(tmp_path_factory) -> tuple[Path, object, list[str]]:
    """Seeds 0-2: seed 0 fresh, seed 1's run directory holds a corrupt checkpoint (its trial
    raises), seed 2 was interrupted after 2 of its 4 episodes (a checkpoint at 2)."""
    out = tmp_path_factory.mktemp("grid") / "broken"
    spec = _spec(out, (0, 1, 2), overrides=("training.episodes=4",))
    bad = spec.run_dir(1)
    bad.mkdir(parents=True)
    (bad / "config.json").write_text(json.dumps(spec.config().to_dict()))
    (bad / "checkpoint.pt").write_bytes(b"not a checkpoint")
    # An interrupted 4-episode run: the checkpoint after the first batch of 2 episodes.
    interrupted = spec.run_dir(2)
    config = apply_overrides(preset("debug"), ["training.episodes=2"])
    train(config, interrupted, seed=2, progress=False)
    (interrupted / "config.json").write_text(json.dumps(spec.config().to_dict()))
    lines: list[str] = []
    result = run_grid(spec, LocalBackend(2), log=lines.append)
    return out, result, lines


def test_a_failed_trial_is_reported_and_the_others_complete(broken_grid) -> None:
    out, result, lines = broken_grid
    assert [t.status for t in result.trials] == ["ok", "failed", "ok"]
    assert not result.complete
    failed = result.trials[1]
    assert failed.seed == 1 and "checkpoint" in failed.traceback.lower()
    assert failed.error.split(":")[0] in failed.traceback  # the exception's type, then message
    assert any("seed 1: FAILED" in line and "--only 1" in line for line in lines)
    state = _grid_json(out)
    assert state["status"] == "incomplete" and state["summary"] == {"ok": 2, "failed": 1}
    assert _trials(out)[1]["error"] == failed.error
    # The interrupted trial resumed from its checkpoint and ran to the configured 4 episodes.
    assert result.trials[2].action == "resumed" and result.trials[2].episodes == 4
    assert result.trials[0].action == "trained"
    assert set(json.loads((out / "eval.json").read_text())["per_run"]) == {
        "debug-seed0",
        "debug-seed2",
    }


def test_a_rerun_skips_finished_trials_and_reruns_only_the_failed_one(
    broken_grid, tmp_path
) -> None:
    out = tmp_path / "broken"
    shutil.copytree(broken_grid[0], out)  # keeps the checkpoints' modification times
    spec = _spec(out, (0, 1, 2), overrides=("training.episodes=4",))
    (spec.run_dir(1) / "checkpoint.pt").unlink()  # the user removes what broke it
    before = {s: (spec.run_dir(s) / "checkpoint.pt").stat().st_mtime_ns for s in (0, 2)}
    with pytest.raises(ValueError, match="another training configuration"):
        run_grid(_spec(out, (0, 1, 2)), log=None)  # episodes=2 is another grid
    lines: list[str] = []
    result = run_grid(spec, LocalBackend(2), only=[1], log=lines.append)
    assert [(t.status, t.action) for t in result.trials] == [
        ("ok", "skipped"),
        ("ok", "trained"),
        ("ok", "skipped"),
    ]
    assert result.complete and _grid_json(out)["status"] == "complete"
    assert any("already finished, skipped: seeds 0, 2" in line for line in lines)
    assert {s: (spec.run_dir(s) / "checkpoint.pt").stat().st_mtime_ns for s in (0, 2)} == before
    assert [r["run"] for r in _rows(out) if r["policy"] == "agent"] == [
        f"debug-seed{s}" for s in (0, 0, 1, 1, 2, 2)
    ]


@pytest.mark.slow
def test_a_killed_trial_is_reported_and_the_queue_goes_on(tmp_path) -> None:
    """One worker: seed 0's process is killed while it trains; the executor breaks, seed 0 is
    reported killed and seed 1, which had not started, runs in a fresh pool."""
    spec = _spec(tmp_path / "killed")
    status = spec.run_dir(0) / "trial.json"
    killed = []

    def kill_seed_0() -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                pid = json.loads(status.read_text())["pid"]
            except (OSError, ValueError, KeyError):
                time.sleep(0.01)
                continue
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
            return

    killer = threading.Thread(target=kill_seed_0)
    killer.start()
    result = run_grid(spec, LocalBackend(1), log=None)
    killer.join()
    assert killed
    assert [t.status for t in result.trials] == ["killed", "ok"]
    assert "worker process died" in result.trials[0].error
    assert _trials(spec.out)[0]["status"] == "killed"


def test_bad_grid_options_exit_2_with_a_message_and_write_nothing(
    tmp_path, monkeypatch, capsys
) -> None:
    out = tmp_path / "g"
    base = ["grid", "--preset", "debug", "--out", str(out)]
    monkeypatch.setitem(sys.modules, "ray", None)  # as if ray were not installed
    assert main([*base, "--backend", "ray"]) == 2
    assert 'pip install "selfprior-mj[ray]"' in capsys.readouterr().err
    for extra, message in [
        (["--model-seeds", "3-1"], "bad seed range '3-1'"),
        (["--model-seeds", "0,0"], "names a seed twice"),
        (["--set", "training.episodez=3"], "unknown field"),
        (["--env-seeds", "0"], "--env-seeds"),
        (["--model-seeds", "0-1", "--only", "5"], "--only [5] not among"),
        (["--address", "auto"], "--address needs --backend ray"),
    ]:
        assert main([*base, *extra]) == 2, extra
        assert message in capsys.readouterr().err, extra
    assert not out.exists()


def test_the_local_backend_reports_a_dead_worker_as_killed() -> None:
    # os._exit is picklable by reference: the worker process exits without returning.
    ((item, outcome),) = list(LocalBackend(1).run(os._exit, [3]))
    assert item == 3 and isinstance(outcome, Lost) and outcome.status == "killed"


@pytest.mark.ray
def test_the_ray_backend_runs_the_same_grid_into_the_same_report(grid, tmp_path) -> None:
    """Ray for real: a local instance started here, one ray.remote task per trial."""
    ray = pytest.importorskip("ray")
    from selfprior_mj.sweep import RayBackend

    out = tmp_path / "ray"
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        result = run_grid(_spec(out), RayBackend(), log=None)
    finally:
        ray.shutdown()
    assert [(t.status, t.action) for t in result.trials] == [("ok", "trained")] * 2
    assert _grid_json(out)["backend"]["name"] == "ray"
    # Trials are seeded: the local grid's report and Ray's agree episode by episode.
    assert _rows(out) == _rows(grid[0])
