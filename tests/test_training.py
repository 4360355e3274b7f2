"""Training (selfprior_mj.training, §4.2's schedule): collected episodes pair each observation
with the action before it, replay keeps episodes apart, a tiny run trains, checkpoints and
resumes, bit-for-bit reproducible runs (same seed; resumed after an interrupt or a kill; with
periodic evaluation on, off or at another cadence), and checkpoints that are safe to load and
survive a torn write."""

from __future__ import annotations

import dataclasses
import json
import math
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
from conftest import ToyCost, debug_agent

from selfprior_mj import tasks
from selfprior_mj.config import Config, apply_overrides, debug
from selfprior_mj.config.presets import INFANT_BABBLING_BIAS
from selfprior_mj.policy import load_agent
from selfprior_mj.serialise import write_npz
from selfprior_mj.training import Episode, Replay, SelfPriorAgent, extend, loop, train
from selfprior_mj.training.checkpoint import (
    CHECKPOINT,
    PREVIOUS,
    CheckpointError,
    read_checkpoint,
    write_checkpoint,
)
from selfprior_mj.training.loop import EpisodePlan, collect, make_envs

ROOT = Path(__file__).resolve().parents[1]
# Long enough for pretraining, several checkpoints and two periodic evaluations.
SHORT = ["training.episodes=10", "training.pretrain_updates=3", "training.checkpoint_every=2"]


def _weights(run: Path) -> dict[str, torch.Tensor]:
    return read_checkpoint(run)["agent"]["networks"]


def _differing(a: Path, b: Path) -> list[str]:
    wa, wb = _weights(a), _weights(b)
    assert wa.keys() == wb.keys()
    return [key for key in wa if not torch.equal(wa[key], wb[key])]


# -- collected episodes and replay -------------------------------------------------------------


def test_an_agent_trains_on_a_body_with_several_patches_each_kept_under_its_name(
    tmp_path,
) -> None:
    """The whole infant's five patches reach the encoder, the replay and the episode files
    under their observation names, and the trained agent loads and acts."""
    config = apply_overrides(
        debug(),
        [
            "training.task=sticker_reach_infant",
            "training.babbling_bias=" + ",".join(map(str, INFANT_BABBLING_BIAS)),
            "training.episodes=4",
        ],
    )
    env = tasks.load("sticker_reach_infant")
    patches = [name for name in env.observation_spec() if name != "proprioception"]
    assert len(patches) == 5
    run = train(config, tmp_path / "run", progress=False)
    saved = Episode.load(max((run / "episodes").glob("*.npz")))
    assert list(saved.skin) == patches
    assert all(saved.skin[p].shape[1:] == env.observation_spec()[p].shape for p in patches)
    agent = load_agent(run)
    assert agent.model.world_model.patches == tuple(patches)
    action = agent.act(env.reset())
    assert action.shape == (10,) and np.abs(action).max() <= 1.0


def test_environments_of_a_run_resumed_late_get_valid_seeds() -> None:
    """A run resumed at episode 640 asks for env seeds (seed + 7919 * 640) * 1000 + i > 2**32,
    which dm_control's RandomState refuses (it crashed ``--resume`` past ~540 episodes)."""
    config = apply_overrides(debug(), ["training.envs=2"])
    envs = make_envs(config, seed=3 + 7919 * 640)
    assert len(envs) == 2
    for env in envs:
        assert np.isfinite(env.reset().observation["proprioception"]).all()


def test_collected_episodes_pair_each_observation_with_the_action_before_it() -> None:
    config = apply_overrides(debug(), ["training.envs=1", "training.episode_length=12"])
    agent = debug_agent(config)
    envs = make_envs(config, seed=3)
    (episode,), _ = collect(
        agent, envs, [EpisodePlan("random", None)], config, np.random.default_rng(0)
    )
    assert len(episode) == 13  # o_0 .. o_12
    np.testing.assert_array_equal(episode.prev_action[0], 0.0)
    # Replay the recorded actions in a fresh copy of the env: o_t must follow from a_{t-1}.
    env = make_envs(config, seed=3)[0]
    env.task.attach_step = None
    time_step = env.reset()
    np.testing.assert_allclose(time_step.observation["proprioception"], episode.proprioception[0])
    for t in range(1, len(episode)):
        time_step = env.step(episode.prev_action[t])
        np.testing.assert_allclose(
            time_step.observation["proprioception"], episode.proprioception[t]
        )


def test_the_privileged_cost_is_the_distance_while_a_sticker_is_on_and_zero_without() -> None:
    """Pipeline validation only: cm to the sticker once attached (step 4 here), 0 before."""
    config = apply_overrides(
        debug(),
        ["training.envs=1", "training.episode_length=12", "efe.self_prior=0"]
        + ["efe.privileged_reward=true"],
    )
    agent = debug_agent(config)
    envs = make_envs(config, seed=3)
    (episode,), _ = collect(
        agent, envs, [EpisodePlan("random", 4)], config, np.random.default_rng(0)
    )
    np.testing.assert_array_equal(episode.cost_target[:4], 0.0)
    assert (episode.cost_target[4:] > 0).all() and (episode.cost_target[4:] < 20).all()


def test_collection_records_what_a_plugged_learned_cost_reads_and_replay_carries_it() -> None:
    """Collection asks the agent's learned cost, whichever it is, for each step's target from the
    task's info; an agent without one records none."""
    config = apply_overrides(debug(), ["training.envs=1", "training.episode_length=12"])
    toy = ToyCost(config.rssm.deterministic)
    envs = make_envs(config, seed=3)
    plan = [EpisodePlan("random", 4)]
    (episode,), _ = collect(
        debug_agent(config, learned_cost=toy), envs, plan, config, np.random.default_rng(0)
    )
    np.testing.assert_array_equal(episode.cost_target, np.arange(13, dtype=np.float32))
    (plain,), _ = collect(debug_agent(config), envs, plan, config, np.random.default_rng(0))
    assert plain.cost_target is None
    replay = Replay(capacity=2)
    replay.add(episode)
    batch = replay.sample(4, 5, np.random.default_rng(0))
    assert batch["cost_target"].shape == (4, 5)
    np.testing.assert_array_equal(np.diff(batch["cost_target"], axis=1), 1.0)  # step by step
    replay.add(plain)  # a batch carries targets only when every sequence has them
    assert "cost_target" not in replay.sample(16, 5, np.random.default_rng(0))


def test_episodes_keep_the_cost_target_and_those_saved_as_privileged_still_load(tmp_path) -> None:
    """``cost_target`` round-trips through ``Episode.save``; an episode written when the only
    learned cost's target was saved as ``privileged`` loads with it as its ``cost_target``."""
    T = 6
    arrays = {
        "tactile": np.zeros((T, 80, 30), np.uint8),
        "proprioception": np.zeros((T, 3), np.float32),
        "prev_action": np.zeros((T, 3), np.float32),
        "sticker": np.array(True),
        "policy": np.array("random"),
    }
    target = np.linspace(0, 5, T, dtype=np.float32)
    write_npz(tmp_path / "old.npz", arrays | {"privileged": target})
    old = Episode.load(tmp_path / "old.npz")
    np.testing.assert_array_equal(old.cost_target, target)
    old.save(tmp_path / "new.npz")
    assert "cost_target" in np.load(tmp_path / "new.npz").files
    np.testing.assert_array_equal(Episode.load(tmp_path / "new.npz").cost_target, target)
    write_npz(tmp_path / "plain.npz", arrays)
    assert Episode.load(tmp_path / "plain.npz").cost_target is None


def test_the_privileged_head_keeps_its_checkpoint_names_and_trains_with_the_world_model(
    tmp_path,
) -> None:
    """Pipeline validation only. The head's parameters are ``privileged_head.*`` in the agent's
    state, as in every checkpoint written of it, and are in the world model's optimiser; a tiny
    run of it trains, checkpoints and reloads."""
    config = apply_overrides(
        debug(), ["efe.self_prior=0", "efe.privileged_reward=true", "training.episodes=4"]
    )
    agent = debug_agent(config)
    names = {"privileged_head.0.weight", "privileged_head.0.bias"}
    names |= {"privileged_head.2.weight", "privileged_head.2.bias"}
    assert {k for k in agent.state_dict() if "head" in k} == names
    optimised = {id(p) for g in agent.optimisers["world_model"].param_groups for p in g["params"]}
    assert {id(p) for p in agent.learned_cost.parameters()} <= optimised
    run = train(config, tmp_path / "run", seed=0, progress=False)
    assert names <= set(_weights(run))
    _, loaded, _ = loop.load_checkpoint(run)
    for key, value in _weights(run).items():
        assert torch.equal(loaded.state_dict()[key], value)


def test_replay_sequences_stay_inside_episodes_and_keep_the_pairing() -> None:
    replay, rng = Replay(capacity=3), np.random.default_rng(0)
    for k in range(3):
        T = 20 + k
        marks = np.arange(T, dtype=np.float32) + 100 * k  # step index, per episode
        replay.add(
            Episode(
                skin={"tactile": np.zeros((T, 80, 30), np.uint8)},
                proprioception=np.stack([marks] * 3, 1),
                prev_action=np.stack([marks - 1] * 3, 1) * (marks > 100 * k)[:, None],
                sticker=bool(k % 2),
                policy="random",
            )
        )
    batch = replay.sample(64, 8, rng)
    p, a = batch["proprioception"][..., 0], batch["prev_action"][..., 0]
    episode = (p // 100).astype(int)
    assert (episode == episode[:, :1]).all()  # never crosses an episode
    np.testing.assert_array_equal(np.diff(p, axis=1), 1.0)  # consecutive steps
    step = p % 100
    np.testing.assert_array_equal(a[step > 0], p[step > 0] - 1)  # a_{t-1} beside o_t
    np.testing.assert_array_equal(batch["is_first"], step == 0)
    np.testing.assert_array_equal(batch["sticker"], episode[:, 0] % 2 == 1)


def _marked_episode(k: int, policy: str, sticker: bool) -> Episode:
    """An 8-step episode whose proprioception reads ``k`` throughout, so a batch row names it."""
    return Episode(
        np.zeros((8, 80, 30), np.uint8),
        np.full((8, 3), k, np.float32),
        np.zeros((8, 3), np.float32),
        sticker=sticker,
        policy=policy,
    )


def test_replay_batches_say_which_sequences_come_from_babbling() -> None:
    replay = Replay(capacity=4)
    for k, policy in enumerate(["random", "agent"]):
        replay.add(_marked_episode(k, policy, sticker=False))
    batch = replay.sample(16, 4, np.random.default_rng(0))
    np.testing.assert_array_equal(batch["random"], batch["proprioception"][:, 0, 0] == 0)


# -- end to end, checkpoints, resume -----------------------------------------------------------


def test_a_tiny_run_trains_checkpoints_and_resumes(tmp_path) -> None:
    run = tmp_path / "run"
    config = apply_overrides(debug(), ["training.episodes=4", "training.checkpoint_every=2"])
    train(config, run, seed=0, progress=False)
    saved = torch.load(run / "checkpoint.pt", weights_only=False)
    assert saved["progress"]["episodes"] == 4 and saved["progress"]["updates"] == 2 * 2
    recorded = json.loads((run / "run.json").read_text())
    assert recorded["seed"] == 0 and "versions" in recorded and "git" in recorded
    assert Config.from_dict(json.loads((run / "config.json").read_text())) == config
    # Lengthen the finished run and resume it: the checkpoint's counters continue.
    with pytest.raises(ValueError, match="trained 4 episodes"):
        extend(run, 3)
    assert extend(run, 6) == dataclasses.replace(
        config, training=dataclasses.replace(config.training, episodes=6)
    )
    (extended,) = json.loads((run / "run.json").read_text())["extended"]
    assert (extended["from"], extended["to"], extended["trained_then"]) == (4, 6, 4)
    assert json.loads((run / "run.json").read_text())["seed"] == 0
    train(config, run, resume=True, progress=False)
    resumed = torch.load(run / "checkpoint.pt", weights_only=False)
    assert resumed["progress"]["episodes"] == 6 and resumed["progress"]["updates"] == 6
    assert len(list((run / "episodes").glob("*.npz"))) == 6
    assert json.loads((run / "config.json").read_text())["training"]["episodes"] == 6
    with pytest.raises(FileExistsError, match="resume"):
        train(config, run, seed=0, progress=False)


def test_checkpoint_round_trip_restores_every_network_and_the_policy(tmp_path) -> None:
    run = tmp_path / "run"
    train(apply_overrides(debug(), ["training.episodes=2"]), run, seed=1, progress=False)
    agent = load_agent(run)
    saved = torch.load(run / "checkpoint.pt", weights_only=False)["agent"]["networks"]
    for key, value in agent.model.state_dict().items():
        torch.testing.assert_close(value, saved[key])
    env = tasks.load("sticker_reach", seed=0, attach_step=0)
    time_step = env.reset()
    action = agent.act(time_step)
    # load_agent acts with the mean action of q(a|s) at the posterior mean, on the run's own
    # config and networks: an agent built from them by hand, filtering the same first frame,
    # gives the same action (a bound on the action could not fail: the actor squashes by tanh).
    config = Config.from_dict(json.loads((run / "config.json").read_text()))
    by_hand = SelfPriorAgent(config, env.observation_spec(), env.action_spec())
    by_hand.load_state_dict(saved)
    expected, _ = by_hand.step_one(
        by_hand.initial_state(1), torch.zeros(1, 3), time_step.observation, True
    )
    np.testing.assert_allclose(action, expected[0].numpy(), rtol=1e-5)
    assert "self_prior" in agent.expected_free_energy and math.isfinite(
        agent.expected_free_energy["total"]
    )
    again = load_agent(run)
    np.testing.assert_allclose(again.act(time_step), action, rtol=1e-5)  # deterministic acting


def test_a_non_finite_loss_stops_with_a_clear_message(tmp_path) -> None:
    from selfprior_mj.training import NonFiniteLoss

    run = tmp_path / "run"
    train(apply_overrides(debug(), ["training.episodes=2"]), run, seed=0, progress=False)
    checkpoint = torch.load(run / "checkpoint.pt", weights_only=False)
    networks = checkpoint["agent"]["networks"]
    networks["self_prior.var"].fill_(-1.0)  # the flow's standardisation turns NaN
    torch.save(checkpoint, run / "checkpoint.pt")
    data = json.loads((run / "config.json").read_text())
    data["training"]["episodes"] = 4
    (run / "config.json").write_text(json.dumps(data))
    before = (run / "checkpoint.pt").read_bytes()
    with pytest.raises(NonFiniteLoss, match="self_prior loss is nan.*checkpoint"):
        train(debug(), run, resume=True, progress=False)
    assert (run / "checkpoint.pt").read_bytes() == before


def test_pretraining_updates_the_world_model_before_the_actor(tmp_path) -> None:
    config = apply_overrides(debug(), ["training.episodes=4", "training.pretrain_updates=3"])
    run = train(config, tmp_path / "run", seed=0, progress=False)
    progress = torch.load(run / "checkpoint.pt", weights_only=False)["progress"]
    assert progress["updates"] == 3 + 2  # pretraining, then one batch of 2 regular updates
    agent = debug_agent(config)
    rng = np.random.default_rng(0)
    replay = Replay(4)
    for path in sorted((run / "episodes").glob("*.npz")):
        replay.add(Episode.load(path))
    actor = [p.clone() for p in agent.actor.parameters()]
    metrics = agent.update(replay.sample(2, 8, rng), rng, behaviour=False)
    assert "loss/world_model" in metrics and "loss/actor" not in metrics
    assert all(torch.equal(a, b) for a, b in zip(actor, agent.actor.parameters(), strict=True))


# -- reproducible runs -------------------------------------------------------------------------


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


def test_a_run_stopped_inside_pretraining_resumes_there_with_the_uninterrupted_weights(
    tmp_path, monkeypatch
) -> None:
    """Checkpoints every 2 of 5 pretraining updates; Ctrl-C at the fourth: the checkpoint holds
    the initial episodes and 2 updates, and the resumed run collects nothing before the 3
    updates it owes, ending with the weights of a run never stopped (and checkpointing inside
    pretraining changes nothing either)."""
    overrides = [*SHORT, "training.pretrain_updates=5"]
    every2 = apply_overrides(debug(), [*overrides, "training.pretrain_checkpoint_every=2"])
    train(apply_overrides(debug(), overrides), tmp_path / "whole", seed=5, progress=False)
    train(every2, tmp_path / "every2", seed=5, progress=False)
    assert _differing(tmp_path / "whole", tmp_path / "every2") == []
    update, pretraining = SelfPriorAgent.update, []

    def interrupted(self, batch, rng, behaviour=True):
        if not behaviour:
            pretraining.append(1)
            if len(pretraining) == 4:
                raise KeyboardInterrupt
        return update(self, batch, rng, behaviour=behaviour)

    monkeypatch.setattr(SelfPriorAgent, "update", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train(every2, tmp_path / "cut", seed=5, progress=False)
    progress = read_checkpoint(tmp_path / "cut")["progress"]
    assert (progress["episodes"], progress["updates"]) == (every2.training.initial_episodes, 2)
    monkeypatch.setattr(SelfPriorAgent, "update", update)
    train(every2, tmp_path / "cut", resume=True, progress=False)
    assert _differing(tmp_path / "whole", tmp_path / "cut") == []
    assert len(list((tmp_path / "cut" / "episodes").glob("*.npz"))) == every2.training.episodes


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
    """The periodic evaluation of ``selfprior-mj train --probes`` (episodes, self-prior probes,
    imagination probes, all of which sample) runs in its own random stream: on, off or at
    another cadence, the weights are the same."""
    from selfprior_mj.cli.train import _periodic

    base = apply_overrides(debug(), [*SHORT, "training.episode_length=40"])
    for name, cadence in (("off", 0), ("every2", 2), ("every4", 4)):
        config = apply_overrides(base, [f"training.eval_every={cadence}"])
        train(config, tmp_path / name, seed=5, progress=False, evaluate_fn=_periodic(probes=True))
    assert len((tmp_path / "every2" / "eval.jsonl").read_text().splitlines()) == 5
    assert _differing(tmp_path / "off", tmp_path / "every2") == []
    assert _differing(tmp_path / "off", tmp_path / "every4") == []


# -- safe checkpoints --------------------------------------------------------------------------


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
    # What the message says to do works: the previous checkpoint resumes, and the run goes on
    # from its 4 episodes to the configured 6.
    (run / CHECKPOINT).write_bytes((run / PREVIOUS).read_bytes())
    train(config, run, resume=True, progress=False)
    assert read_checkpoint(run)["progress"]["episodes"] == 6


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
    same = lambda a, b: torch.equal(a["keys"], b["keys"]) and a["pos"] == b["pos"]
    # The run has moved its environments' streams on from the fresh ones of the same seed, so
    # restoring them is seen: every stream is back where the checkpoint left it.
    assert not all(map(same, loop.env_states(envs), checkpoint["env_rng"]))
    loop.set_env_states(envs, checkpoint["env_rng"])
    assert all(map(same, loop.env_states(envs), checkpoint["env_rng"]))


def test_stage_clock_counts_compilation_apart_from_the_stage_it_falls_in() -> None:
    """The first calls of compiled pieces are compilation, whatever stage calls them."""
    from selfprior_mj.training import StageClock

    class Compiling:
        compile_seconds = 0.0

    agent, stages = Compiling(), {"pretraining": 1.0}
    clock = StageClock(stages, agent)
    with clock("pretraining"):
        time.sleep(0.02)
        agent.compile_seconds += 0.01  # as a first call would
    assert stages["compilation"] == pytest.approx(0.01)
    assert 1.01 <= stages["pretraining"] < 1.5  # the earlier sum, plus the stage minus compiling
