"""The training core: one filter step and one imagination, bit-for-bit reproducible runs (same
seed; resumed after an interrupt or a kill; with periodic evaluation on, off or at another
cadence), and checkpoints that are safe to load and survive a torn write."""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from selfprior_mj import tasks
from selfprior_mj.config import apply_overrides, debug
from selfprior_mj.evaluation import load_agent
from selfprior_mj.training import SelfPriorAgent, loop, train
from selfprior_mj.training.checkpoint import (
    CHECKPOINT,
    PREVIOUS,
    CheckpointError,
    read_checkpoint,
    write_checkpoint,
)
from selfprior_mj.world_model import imagine, open_loop

ROOT = Path(__file__).resolve().parents[1]
ENV = tasks.load("sticker_reach")
# Long enough for pretraining, several checkpoints and two periodic evaluations.
SHORT = ["training.episodes=10", "training.pretrain_updates=3", "training.checkpoint_every=2"]


def _weights(run: Path) -> dict[str, torch.Tensor]:
    return read_checkpoint(run)["agent"]["networks"]


def _differing(a: Path, b: Path) -> list[str]:
    wa, wb = _weights(a), _weights(b)
    assert wa.keys() == wb.keys()
    return [key for key in wa if not torch.equal(wa[key], wb[key])]


# -- one filter step, one imagination ---------------------------------------------------------


def test_acting_and_observe_share_one_filter_step(monkeypatch) -> None:
    """``SelfPriorAgent.step`` (acting) and ``RSSM.observe`` (training) both filter through
    ``RSSM.filter_step``, and agree on the first frame of an episode."""
    torch.manual_seed(0)
    agent = SelfPriorAgent(debug(), ENV.observation_spec(), ENV.action_spec())
    rssm = agent.world_model.rssm
    calls = []
    step = rssm.filter_step

    def counting(*args, **kwargs):
        calls.append(1)
        return step(*args, **kwargs)

    monkeypatch.setattr(rssm, "filter_step", counting)
    tactile, proprio = torch.rand(2, 3, 80, 30), torch.rand(2, 3, 3) * 0.01
    actions = torch.rand(2, 3, 3) * 2 - 1
    first = torch.tensor([[True, False, False]] * 2)
    with torch.no_grad():
        embedding = agent.world_model.encoder(tactile, agent.normalise(proprio))
        posterior, _ = rssm.observe(embedding, actions, first)
    assert len(calls) == 3
    _, state = agent.step(
        agent.initial_state(2), actions[:, 0], tactile[:, 0], proprio[:, 0], first[:, 0]
    )
    assert len(calls) == 4
    torch.testing.assert_close(state.mean, posterior.mean[:, 0])
    torch.testing.assert_close(state.h, posterior.h[:, 0])


def test_imagination_of_an_open_loop_plan_is_the_prior_step_by_step() -> None:
    torch.manual_seed(0)
    agent = SelfPriorAgent(debug(), ENV.observation_spec(), ENV.action_spec())
    rssm = agent.world_model.rssm
    start = rssm.prior(rssm.initial(4), torch.zeros(4, 3))
    plan = torch.rand(5, 3) * 2 - 1
    torch.manual_seed(7)
    rollout = imagine(rssm.prior, start, open_loop(plan), horizon=5)
    torch.manual_seed(7)
    state = start
    for t in range(5):
        state = rssm.prior(state, plan[t].expand(4, -1))
        assert torch.equal(rollout.states.h[t + 1], state.h)
        assert torch.equal(rollout.future.s[t], state.s)
    assert rollout.actions.shape == (5, 4, 3) and rollout.log_probs is None


def test_training_diagnostics_and_planning_all_imagine_through_one_rollout(monkeypatch) -> None:
    """The actor-critic's update, the diagnostics' open-loop probes and the planner all call
    ``world_model.imagine``."""
    import selfprior_mj.training.agent as agent_module
    from selfprior_mj.evaluation import diagnostics, planning

    calls = []

    def counting(*args, **kwargs):
        calls.append(kwargs.get("horizon", args[3] if len(args) > 3 else None))
        return imagine(*args, **kwargs)

    for module in (agent_module, diagnostics, planning):
        monkeypatch.setattr(module, "imagine", counting)
    torch.manual_seed(0)
    config = debug()
    agent = SelfPriorAgent(config, ENV.observation_spec(), ENV.action_spec())
    state = agent.initial_state(1)
    agent._learn_behaviour_once(agent.initial_state(8), np.random.default_rng(0))
    with torch.no_grad():
        diagnostics._imagined_efe(agent, state, np.zeros((4, 3)), samples=2)
        planning.plan_first_action(
            agent.world_model.rssm.prior, lambda s: s.h.sum(-1), state, 3, sequences=4, horizon=3
        )
    assert calls == [config.actor_critic.horizon, 4, 3]


# -- reproducible runs ----------------------------------------------------------------------


@pytest.mark.parametrize("threads", [1, 2])
def test_the_same_seed_gives_the_same_weights_bit_for_bit(tmp_path, threads) -> None:
    config = apply_overrides(debug(), SHORT)
    for name in ("a", "b"):
        train(config, tmp_path / name, seed=5, progress=False, threads=threads)
    assert _differing(tmp_path / "a", tmp_path / "b") == []
    recorded = json.loads((tmp_path / "a" / "run.json").read_text())
    assert recorded["threads"] == threads
    train(config, tmp_path / "other", seed=6, progress=False, threads=threads)
    assert _differing(tmp_path / "a", tmp_path / "other")  # the seed matters


_TRAIN_SCRIPT = textwrap.dedent(
    """
    import sys
    from selfprior_mj.config import apply_overrides, debug
    from selfprior_mj.training import train
    run, resume, overrides = sys.argv[1], sys.argv[2] == "resume", sys.argv[3:]
    config = apply_overrides(debug(), overrides)
    train(config, run, seed=5, progress=False, resume=resume)
    """
)


def _train_in_subprocess(run: Path, overrides: list[str], resume: bool = False, env=None):
    return subprocess.Popen(
        [sys.executable, "-c", _TRAIN_SCRIPT, str(run), "resume" if resume else "new", *overrides],
        cwd=ROOT,
        env={**os.environ, **(env or {})},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def test_compiled_training_on_two_threads_is_reproducible_across_processes(tmp_path) -> None:
    """The optimised path (``training.compile``, two threads) gives the same weights in two
    processes; its random draws differ from the eager path's, so its weights do too."""
    overrides = [*SHORT, "training.compile=true", "training.threads=2"]
    cache = {"TORCHINDUCTOR_CACHE_DIR": str(tmp_path / "inductor")}
    for name in ("a", "b"):
        process = _train_in_subprocess(tmp_path / name, overrides, env=cache)
        assert process.wait(timeout=600) == 0, process.stderr.read().decode()[-2000:]
    assert _differing(tmp_path / "a", tmp_path / "b") == []


def test_a_run_interrupted_and_resumed_ends_with_the_uninterrupted_weights(
    tmp_path, monkeypatch
) -> None:
    """Ctrl-C after some episodes, ``--resume``: every random stream comes back from the
    checkpoint (numpy's, torch's, each environment's), so the weights match bit for bit."""
    config = apply_overrides(debug(), SHORT)
    train(config, tmp_path / "whole", seed=5, progress=False)
    collect, calls = loop.collect, []

    def interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == 4:  # during the fourth batch of episodes, after two checkpoints
            raise KeyboardInterrupt
        return collect(*args, **kwargs)

    monkeypatch.setattr(loop, "collect", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train(config, tmp_path / "cut", seed=5, progress=False)
    assert read_checkpoint(tmp_path / "cut")["progress"]["episodes"] == 6
    monkeypatch.setattr(loop, "collect", collect)
    train(config, tmp_path / "cut", resume=True, progress=False)
    assert _differing(tmp_path / "whole", tmp_path / "cut") == []


def test_a_run_killed_at_any_moment_and_resumed_ends_with_the_uninterrupted_weights(
    tmp_path,
) -> None:
    """kill -9 of a training process, at whatever point it has reached after its first
    checkpoint, then resume: the uninterrupted run's weights."""
    overrides = [*SHORT, "training.episodes=16"]
    train(apply_overrides(debug(), overrides), tmp_path / "whole", seed=5, progress=False)
    process = _train_in_subprocess(tmp_path / "killed", overrides)
    deadline = time.monotonic() + 120
    while not (tmp_path / "killed" / PREVIOUS).exists() and process.poll() is None:
        assert time.monotonic() < deadline, "no second checkpoint within two minutes"
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)
    done = read_checkpoint(tmp_path / "killed")["progress"]["episodes"]
    resumed = _train_in_subprocess(tmp_path / "killed", overrides, resume=True)
    assert resumed.wait(timeout=300) == 0, resumed.stderr.read().decode()[-2000:]
    assert done < 16  # killed on the way, not after the end
    assert _differing(tmp_path / "whole", tmp_path / "killed") == []


def test_periodic_evaluation_and_its_cadence_change_nothing_in_training(tmp_path) -> None:
    """The periodic evaluation of ``train.py`` (episodes, self-prior probes, imagination probes,
    all of which sample) runs in its own random stream: on, off or at another cadence, the
    weights are the same."""
    sys.path.insert(0, str(ROOT))
    try:
        import train as main_job
    finally:
        sys.path.remove(str(ROOT))
    base = apply_overrides(debug(), [*SHORT, "training.episode_length=40"])
    for name, cadence in (("off", 0), ("every2", 2), ("every4", 4)):
        config = apply_overrides(base, [f"training.eval_every={cadence}"])
        train(config, tmp_path / name, seed=5, progress=False, evaluate_fn=main_job._periodic_eval)
    assert len((tmp_path / "every2" / "eval.jsonl").read_text().splitlines()) == 5
    assert _differing(tmp_path / "off", tmp_path / "every2") == []
    assert _differing(tmp_path / "off", tmp_path / "every4") == []


# -- safe checkpoints ---------------------------------------------------------------------------


class _Payload:
    """Unpickling this runs a command: what a checkpoint must never be able to do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _plant(run: Path, marker: Path) -> None:
    """Replaces the run's checkpoint by one that would run a command when unpickled."""
    checkpoint = torch.load(run / CHECKPOINT, weights_only=True)
    checkpoint["agent"]["payload"] = _Payload(marker)
    torch.save(checkpoint, run / CHECKPOINT)


def _resume_with_train_py(run: Path) -> subprocess.CompletedProcess:
    """``python train.py --resume RUN``, as a user types it."""
    return subprocess.run(
        [sys.executable, "train.py", "--resume", str(run), "--no-video"],
        cwd=ROOT,
        capture_output=True,
        check=False,
        text=True,
        timeout=300,
    )


def test_no_path_to_a_checkpoint_unpickles_code(tmp_path) -> None:
    from selfprior_mj.sweep import trial

    run, marker = tmp_path / "run", tmp_path / "ran"
    train(apply_overrides(debug(), ["training.episodes=2"]), run, seed=0, progress=False)
    _plant(run, marker)
    for load in (
        lambda: loop.load_checkpoint(run),
        lambda: load_agent(run),
        lambda: trial._progress(run),
        lambda: train(debug(), run, resume=True, progress=False),
    ):
        with pytest.raises(CheckpointError, match="could run code"):
            load()
    done = _resume_with_train_py(run)
    assert done.returncode == 2 and "could run code" in done.stderr
    assert not marker.exists()
    with pytest.raises(pickle.UnpicklingError):  # what weights_only=True guards against
        torch.load(run / CHECKPOINT, weights_only=True)


def test_a_torn_checkpoint_is_one_line_naming_the_file_and_the_previous_one_is_kept(
    tmp_path,
) -> None:
    run = tmp_path / "run"
    config = apply_overrides(debug(), ["training.episodes=6", "training.checkpoint_every=2"])
    train(config, run, seed=0, progress=False)
    assert read_checkpoint(run / PREVIOUS)["progress"]["episodes"] == 4
    assert read_checkpoint(run)["progress"]["episodes"] == 6
    data = (run / CHECKPOINT).read_bytes()
    (run / CHECKPOINT).write_bytes(data[: len(data) // 2])  # a copy cut short
    with pytest.raises(CheckpointError, match="truncated or corrupt.*previous checkpoint"):
        load_agent(run)
    done = _resume_with_train_py(run)
    assert done.returncode == 2
    message = done.stderr.strip()
    assert len(message.splitlines()) == 1 and "Traceback" not in message
    assert str(run / CHECKPOINT) in message and PREVIOUS in message
    # What the message says to do works: the previous checkpoint resumes.
    (run / CHECKPOINT).write_bytes((run / PREVIOUS).read_bytes())
    assert read_checkpoint(run)["progress"]["episodes"] == 4


def test_writing_a_checkpoint_leaves_no_partial_file_and_keeps_one_previous(tmp_path) -> None:
    for episodes in (2, 4, 6):
        write_checkpoint(tmp_path, {"progress": {"episodes": episodes}, "x": torch.ones(3)})
    assert {p.name for p in tmp_path.iterdir()} == {CHECKPOINT, PREVIOUS}
    assert read_checkpoint(tmp_path / PREVIOUS)["progress"]["episodes"] == 4


def test_the_checkpoint_holds_every_random_stream_as_plain_data(tmp_path) -> None:
    run = tmp_path / "run"
    train(apply_overrides(debug(), ["training.episodes=2"]), run, seed=0, progress=False)
    checkpoint = read_checkpoint(run)  # weights_only: plain data by construction
    assert {"numpy_rng", "torch_rng", "env_rng", "agent", "progress"} <= checkpoint.keys()
    assert len(checkpoint["env_rng"]) == debug().training.envs
    envs = loop.make_envs(debug(), seed=0)
    loop.set_env_states(envs, checkpoint["env_rng"])
    assert loop.env_states(envs)[0]["pos"] == checkpoint["env_rng"][0]["pos"]
