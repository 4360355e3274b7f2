"""The command line: `selfprior-mj doctor`, `video`, `actor-offline` and the main job
`selfprior-mj train` (`train.py`)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *args], check=False, capture_output=True, text=True, cwd=ROOT
    )


def test_doctor_reports_versions_and_working_backends() -> None:
    done = _run("-m", "selfprior_mj", "doctor")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "mujoco" in done.stdout and "MUJOCO_GL" in done.stdout
    assert "offscreen rendering works with:" in done.stdout


def test_main_job_renders_a_babbling_episode_with_a_sticker(tmp_path) -> None:
    out = tmp_path / "random.mp4"
    done = _run(
        "-m",
        "selfprior_mj",
        "video",
        "--steps",
        "40",
        "--attach-step",
        "10",
        "--size",
        "96",
        "--out",
        str(out),
    )
    assert done.returncode == 0, done.stderr
    assert "sticker on at t=10" in done.stdout and str(out) in done.stdout
    assert len(iio.imread(out, index=None)) == 41


def test_train_py_runs_the_debug_preset_then_resumes(tmp_path) -> None:
    """``python train.py`` is ``selfprior-mj train``: it trains, writes one evaluation record
    (the protocol with the sampled agent and every control) and, with ``--probes``, the research
    probes beside each periodic evaluation and once at the end."""
    run = tmp_path / "run"
    done = _run(
        "train.py",
        "--preset",
        "debug",
        "--run-dir",
        str(run),
        "--eval-seeds",
        "1",
        "--no-video",
        "--probes",
        "--set",
        "training.episodes=4",
        "--set",
        "training.eval_every=4",
    )
    assert done.returncode == 0, done.stderr
    assert "trained 4 episodes" in done.stdout and "imagined steps of keeping still" in done.stdout
    # At the end, where the time went, stage by stage, with the machine.
    report = done.stdout[done.stdout.index("where the time went (") :]
    assert "cores, " in report.splitlines()[0]
    assert {"training", "final evaluation", "total"} <= {
        line.rsplit(maxsplit=2)[0].strip() for line in report.splitlines()[1:]
    }
    (periodic,) = [json.loads(line) for line in (run / "eval.jsonl").read_text().splitlines()]
    assert periodic["episodes_done"] == 4 and "reversals" in periodic
    assert "world_model/sticker_in_imagination/moved" in periodic
    assert not (run / "eval.json").exists()  # one record: evaluation/eval.json
    report = json.loads((run / "evaluation" / "eval.json").read_text())
    assert set(report["aggregates"]) == {"agent", "sampled", "phantom", "random", "babbler"}
    probes = json.loads((run / "probes.json").read_text())
    assert "self_prior/sticker/hidden" in probes["self_prior_by_frame_type"]
    assert len(probes["self_prior_by_distance"]["log_prob"]) == 8
    assert set(probes["sticker_in_imagination"]) >= {"posterior", "still", "moved"}
    assert (run / "evaluation" / "fig8b_efe.png").is_file()
    done = _run("train.py", "--resume", str(run), "--eval-seeds", "1", "--no-video")
    assert done.returncode == 0, done.stderr  # already complete: evaluates and stops
    done = _run("train.py", "--resume", str(run), "--episodes", "3", "--no-video")
    assert done.returncode == 2 and "trained 4 episodes" in done.stderr
    done = _run(
        "train.py", "--resume", str(run), "--episodes", "6", "--eval-seeds", "1", "--no-video"
    )
    assert done.returncode == 0 and "trained 6 episodes" in done.stdout, done.stderr
    done = _run("train.py", "--preset", "debug", "--run-dir", str(run))
    assert done.returncode == 2 and "--resume" in done.stderr
    done = _run("train.py", "--set", "training.episodez=3")
    assert done.returncode == 2 and "unknown field" in done.stderr


def test_bad_options_exit_2_with_a_message_and_write_nothing(tmp_path) -> None:
    out = tmp_path / "x.mp4"
    done = _run("-m", "selfprior_mj", "video", "--task", "nope", "--out", str(out))
    assert done.returncode == 2 and "unknown task 'nope'" in done.stderr
    done = _run("-m", "selfprior_mj", "video", "--attach-step", "-4", "--out", str(out))
    assert done.returncode == 2 and "attach_step" in done.stderr
    assert not out.exists()


def test_actor_offline_trains_only_the_actor_and_utility(tmp_path, capsys) -> None:
    """``selfprior-mj actor-offline``: the run's frozen models are untouched, the run directory
    unchanged, and overrides outside the behaviour learner are refused."""
    import torch

    from selfprior_mj.cli import main
    from selfprior_mj.config import debug
    from selfprior_mj.probes.offline import train_actor_offline
    from selfprior_mj.training import load_checkpoint, train

    run = tmp_path / "run"
    train(debug(), run, seed=0, progress=False)
    before = sorted(p.name for p in run.rglob("*"))
    _, agent, _ = load_checkpoint(run)
    frozen = {k: v.clone() for k, v in agent.world_model.state_dict().items()}
    reported: list[dict] = []
    records = train_actor_offline(run, 2, seeds=[0], progress=False, report=reported.append)
    assert [r["updates"] for r in records] == [0, 2] and reported == records
    assert sorted(p.name for p in run.rglob("*")) == before
    _, again, _ = load_checkpoint(run)
    assert all(torch.equal(again.world_model.state_dict()[k], v) for k, v in frozen.items())
    assert main(["actor-offline", str(run), "--updates", "1", "--seeds", "1", "--quiet"]) == 0
    assert "after      1 updates: reach" in capsys.readouterr().out
    # sampled actions move the hand elsewhere than the same fresh actor's mean
    sampled = train_actor_offline(run, 1, seeds=[0], deterministic=False, progress=False)
    assert sampled[0]["closest_mm"] != records[0]["closest_mm"]
    assert main(["actor-offline", str(run), "--set", "rssm.lr=1", "--quiet"]) == 2
    assert "only actor_critic" in capsys.readouterr().err


def test_the_discrete_command_hands_every_option_to_the_discrete_experiment(capsys) -> None:
    from selfprior_mj.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(["discrete", "--help"])
    assert exit_.value.code == 0 and "--babbling-steps" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_:
        main(["discrete", "--babbling-steps", "0"])
    assert exit_.value.code == 2 and "positive integer" in capsys.readouterr().err
