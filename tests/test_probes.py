"""The research probes (selfprior_mj.probes): frame types and scores, the sticker the model
draws and keeps, scripted reaches, and planning on the model."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import place_hand

from selfprior_mj import tasks
from selfprior_mj.config import preset
from selfprior_mj.evaluation import ProtocolConfig, run_protocol, score
from selfprior_mj.probes.babbling import where_the_hand_rests
from selfprior_mj.probes.diagnostics import (
    FRAME_TYPES,
    _frame_type,
    decoded_sticker,
    self_prior_by_distance,
    self_prior_by_frame_type,
    sticker_in_imagination,
)
from selfprior_mj.training.agent import SelfPriorAgent


@pytest.mark.parametrize(
    ("hand", "sticker", "expected"),
    [
        ((0.070, 0.025, 0.015), None, "clean/no_touch"),  # raised above the skin
        ((0.070, 0.025, 0.0), None, "clean/touch"),
        ((0.070, 0.025, 0.015), (0.020, 0.012), "sticker/no_touch"),
        ((0.070, 0.025, 0.0), (0.020, 0.012), "sticker/touch_elsewhere"),
        ((0.020, 0.012, 0.005), (0.020, 0.012), "sticker/covering"),  # 5 mm up: both show
        ((0.0215, 0.012, 0.0), (0.020, 0.012), "sticker/hidden"),  # 1.5 mm off, pressing
        ((0.0235, 0.012, 0.0), (0.020, 0.012), "sticker/covering"),  # 3.5 mm off: rim shows
    ],
)
def test_frame_types_follow_what_the_skin_shows(hand, sticker, expected) -> None:
    env = tasks.load("sticker_reach", seed=0)
    env.reset()
    place_hand(env.physics, *hand)
    if sticker is not None:
        env.task.attach_sticker(env.physics, position=sticker)
    assert _frame_type(env) == expected


def test_every_frame_of_the_episodes_is_scored_once() -> None:
    config = preset("debug")
    env = tasks.load("sticker_reach")
    model = SelfPriorAgent(config, env.observation_spec(), env.action_spec())
    model.self_prior.update_statistics(model.self_prior.mean[None].repeat(2, 1) + 1.0)
    result = self_prior_by_frame_type(model, seeds=[0, 1], episode_length=30, attach_step=10)
    assert set(result) == set(FRAME_TYPES)
    assert sum(r["frames"] for r in result.values()) == 2 * 31
    assert sum(result[f"clean/{k}"]["frames"] for k in ("touch", "no_touch")) >= 2 * 10


def test_the_decoded_sticker_reads_the_sticker_taxels_only(monkeypatch) -> None:
    """A decoder that draws the true frame scores 1, one that never draws the sticker 0."""
    config = preset("debug")
    env = tasks.load("sticker_reach")
    model = SelfPriorAgent(config, env.observation_spec(), env.action_spec())
    frames = {}

    def truth(sticker_on: bool):
        def decode(state):
            physics = frames["env"].physics
            tactile = torch.as_tensor(physics.tactile(sticker_on=sticker_on))[None]
            return {"tactile": tactile}, torch.zeros(1, 3)

        return decode

    original_load = tasks.load

    def load(*args, **kwargs):
        frames["env"] = original_load(*args, **kwargs)
        return frames["env"]

    monkeypatch.setattr(tasks, "load", load)
    for sticker_on, expected in ((True, 1.0), (False, 0.0)):
        model.world_model.decode = truth(sticker_on)
        result = decoded_sticker(model, seeds=[0], episode_length=30, attach_step=10)
        assert result["frames"] > 0 and result["intensity"] == pytest.approx(expected)


def test_the_planner_is_seeded_by_the_evaluation_seed_and_needs_a_cost_the_run_has() -> None:
    """The planner's sequences come from a generator seeded by the evaluation seed: the same seed
    plans the same actions, another seed others; a privileged cost needs the privileged run."""
    from selfprior_mj.probes.planning import mpc_policy

    config = preset("debug")
    env = tasks.load("sticker_reach")
    model = SelfPriorAgent(config, env.observation_spec(), env.action_spec())
    with pytest.raises(ValueError, match=r"one this run has, \['self_prior'\]"):
        mpc_policy(model, cost="privileged")  # a run of the privileged preset has it
    make = mpc_policy(model, cost="self_prior", sequences=8, horizon=3)

    def actions(k: int) -> np.ndarray:
        policy, time_step, out = make(env, k), env.reset(), []
        for _ in range(3):
            out.append(policy(time_step))
            time_step = env.step(out[-1])
        return np.array(out)

    env = tasks.load("sticker_reach", seed=5)
    first = actions(0)
    env = tasks.load("sticker_reach", seed=5)
    assert np.array_equal(first, actions(0))
    env = tasks.load("sticker_reach", seed=5)
    assert not np.allclose(first, actions(1))
    result = score(
        mpc_policy(model, sequences=4, horizon=2),
        ProtocolConfig(seeds=(0,), attach_step=2, episode_length=8, reach_window=6),
    )
    assert result["episodes"] == 1


def test_the_scripted_reacher_removes_every_evaluation_sticker_quickly() -> None:
    """The task can be solved: a reacher that reads the true state removes the sticker within
    40 steps of attachment on each of the 8 first evaluation seeds."""
    from selfprior_mj.probes.scripted import scripted_reach

    config = ProtocolConfig(seeds=range(8), episode_length=160, baselines=False, phantom=False)
    for travel in ("lifted", "skin"):
        result = run_protocol(
            {travel: lambda env, k, travel=travel: scripted_reach(env, k, travel)},
            config,
            progress=False,
        )
        removal = [e.metrics["time_to_removal"] for e in result.of("agent")]
        assert all(t is not None and t <= 40 for t in removal), (travel, removal)
    with pytest.raises(ValueError, match="lifted or skin"):
        scripted_reach(tasks.load("sticker_reach"), 0, "hover")


def test_on_the_whole_infant_the_scripted_reacher_removes_the_sticker_with_either_hand() -> None:
    """The probes' reacher on a body with two arms: the hand nearest the sticker reaches, moved
    by its own arm's lattice and, where the sticker's patch rides on the other arm, by that
    arm's; on the first evaluation seeds the sticker lies on both forearms and the torso, both
    hands reach, and every sticker comes off within 40 steps of attachment."""
    from selfprior_mj.probes.scripted import scripted_reach

    config = ProtocolConfig(
        task="sticker_reach_infant",
        seeds=range(4),
        episode_length=150,
        baselines=False,
        phantom=False,
    )
    for travel in ("lifted", "skin"):
        result = run_protocol(
            {travel: lambda env, k, travel=travel: scripted_reach(env, k, travel)},
            config,
            progress=False,
        )
        episodes = result.of("agent")
        removal = [e.metrics["time_to_removal"] for e in episodes]
        assert all(t is not None and t <= 40 for t in removal), (travel, removal)
        assert {e.metrics["hand"] for e in episodes} == {"left_hand", "right_hand"}
        assert len({e.metrics["patch"] for e in episodes}) >= 3


def test_the_lattice_moves_the_reaching_arm_and_the_arm_that_carries_the_sticker() -> None:
    from selfprior_mj.probes.scripted import lattice_step_towards, reaching_hand

    env = tasks.load("sticker_reach_infant", seed=0)
    env.reset()
    physics = env.physics
    for patch in ("tactile_torso", "tactile_left_forearm"):
        env.task.attach_sticker(physics, patch=patch)
        hand = reaching_hand(env)
        assert hand == env.task.hand_nearest_sticker(physics)
        allowed = set(physics.joints_moving(hand)) | set(physics.joints_moving(patch))
        before = physics.joint_positions()
        action = lattice_step_towards(env, (*physics.sticker_position(), 0.0))
        assert set(np.flatnonzero(action)) <= allowed and np.abs(action).sum() > 0
        np.testing.assert_array_equal(physics.joint_positions(), before)  # the pose is left
    assert list(physics.joints_moving("tactile_torso")) == []
    with pytest.raises(ValueError, match="no hand or skin patch"):
        physics.joints_moving("tactile_nose")


def test_the_distance_probe_holds_the_reaching_hand_on_the_whole_infant() -> None:
    """On evaluation seed 0 the sticker is on the left forearm and the right hand reaches it,
    both arms moving: the hand is held pressed where asked on the sticker's patch."""
    debug = preset("debug")
    config = dataclasses.replace(
        debug, training=dataclasses.replace(debug.training, task="sticker_reach_infant")
    )
    env = tasks.load("sticker_reach_infant")
    model = SelfPriorAgent(config, env.observation_spec(), env.action_spec())
    result = self_prior_by_distance(
        model, "sticker_reach_infant", seeds=[0], distances_mm=(0, 6), hold=3
    )
    assert result["episodes"] == [1, 1]
    np.testing.assert_allclose(result["held_at_mm"], [0, 6], atol=1.6)
    assert np.isfinite(result["log_prob"]).all() and np.isfinite(result["approach_mm"]).all()


def test_frame_types_on_the_whole_infant_read_any_hand_and_the_stickers_patch() -> None:
    """Babbling as the infant preset babbles, with a sticker on an upper arm halfway: a hand on
    any patch makes a touch frame, and each such frame lights that skin; the sticker's types
    read the sticker's patch."""
    from selfprior_mj.babbling import UniformBabbling

    env = tasks.load("sticker_reach_infant", seed=0)
    babble = UniformBabbling(env.action_spec(), 0, preset("infant").training.babbling_bias)
    time_step, types = env.reset(), []
    for t in range(200):
        if t == 100:
            env.task.attach_sticker(env.physics, patch="tactile_right_upper_arm")
        types.append(_frame_type(env))
        if types[-1] == "clean/touch":
            assert any(frame.max() > 0 for frame in env.physics.touch(sticker_on=False).values())
        if types[-1] == "sticker/hidden":
            on, off = env.physics.touch(True), env.physics.touch(False)
            np.testing.assert_array_equal(
                on["tactile_right_upper_arm"], off["tactile_right_upper_arm"]
            )
        time_step = env.step(babble(time_step))
    assert "clean/touch" in types[:100] and set(types[100:]) <= set(FRAME_TYPES[2:])
    assert "sticker/touch_elsewhere" in types[100:]


def test_the_scripted_reach_diagnostic_scores_every_phase() -> None:
    from selfprior_mj.probes.diagnostics import efe_of_scripted_reach

    config = preset("debug")
    env = tasks.load("sticker_reach")
    model = SelfPriorAgent(config, env.observation_spec(), env.action_spec())
    model.self_prior.update_statistics(model.self_prior.mean[None].repeat(2, 1) + 1.0)
    result = efe_of_scripted_reach(
        model, seeds=[0], attach_step=10, episode_length=60, after_steps=5, samples=2
    )
    (episode,) = result["episodes"]
    assert episode["removed_at"] is not None
    for key in ("before", "attached", "after", "after_never_attached"):
        assert np.isfinite(episode[key]), key
    assert np.isfinite(episode["imagined_reach"]) and np.isfinite(episode["imagined_still"])
    assert result["reach_pays"] == float(episode["imagined_reach"] < episode["imagined_still"])


def test_the_distance_probe_holds_the_hand_where_asked_and_reads_the_actor() -> None:
    """The hand is held pressed at each requested distance (within the probe's 1.5 mm; removal
    off), and an actor whose mean action is to keep still moves it by exactly 0 mm."""
    config = preset("debug")
    env = tasks.load("sticker_reach")
    model = SelfPriorAgent(config, env.observation_spec(), env.action_spec())
    model.self_prior.update_statistics(model.self_prior.mean[None].repeat(2, 1) + 1.0)
    model.actor.forward = lambda features, deterministic=False: torch.zeros(len(features), 3)
    result = self_prior_by_distance(model, seeds=[0, 1], distances_mm=(0, 6, 12), hold=3)
    assert result["distances_mm"] == [0.0, 6.0, 12.0]
    assert result["episodes"] == [2, 2, 2]
    np.testing.assert_allclose(result["held_at_mm"], [0, 6, 12], atol=1.6)
    assert result["approach_mm"] == [0.0, 0.0, 0.0]
    assert np.isfinite(result["log_prob"]).all()


def test_the_distance_probe_scores_removal_by_the_same_frame_without_the_sticker(
    monkeypatch,
) -> None:
    """``removal_gain`` filters the held frame without the sticker from the same state and
    action: where the sticker shows it moves the self-prior's input, and where the frame
    without it is the frame felt (the skin patched to ignore the sticker) it is exactly 0."""
    from selfprior_mj.body import InfantPhysics

    config = preset("debug")
    env = tasks.load("sticker_reach")
    model = SelfPriorAgent(config, env.observation_spec(), env.action_spec())
    model.self_prior_log_prob = lambda state: (state.mean**2).sum(-1)  # any function of it
    result = self_prior_by_distance(model, seeds=[0], distances_mm=(0, 12), hold=3)
    assert all(gain != 0.0 for gain in result["removal_gain"])
    touch = InfantPhysics.touch
    monkeypatch.setattr(InfantPhysics, "touch", lambda self, sticker_on: touch(self, True))
    result = self_prior_by_distance(model, seeds=[0], distances_mm=(0, 12), hold=3)
    assert result["removal_gain"] == [0.0, 0.0]


@pytest.mark.parametrize("drawn", [0.0, 1.0])
def test_the_imagination_probe_reads_the_decoded_sticker_where_the_hand_left_it(
    monkeypatch, drawn
) -> None:
    """A decoder that draws touch everywhere reads 1 in every column, one that draws none 0;
    the moves take the hand further from the sticker than it was held."""
    config = preset("debug")
    env = tasks.load("sticker_reach")
    model = SelfPriorAgent(config, env.observation_spec(), env.action_spec())
    world = model.world_model

    def decode(state):
        shape = (len(state.h), *env.observation_spec()["tactile"].shape)
        return {"tactile": torch.full(shape, drawn)}, torch.zeros(len(state.h), 3)

    monkeypatch.setattr(world, "decode", decode)
    result = sticker_in_imagination(model, seeds=[0, 1], distance_mm=15.0, steps=5, samples=2)
    assert result["episodes"] == 2
    assert result["posterior"] == result["still"] == result["moved"] == drawn
    assert result["moved_to_mm"] > 15.0 + 5.0


# -- where the babbling hand rests ---------------------------------------------------------------


def test_where_the_hand_rests_script_reports_the_rest_and_the_babbler() -> None:
    """``scripts/where_the_hand_rests.py`` (``docs/bodies.md``, step 8) runs on a preset with an
    override and prints the hand's rest and the training babbler's figures."""
    script = Path(__file__).resolve().parent.parent / "scripts" / "where_the_hand_rests.py"
    result = subprocess.run(
        [
            sys.executable,
            str(script),
            "--preset",
            "arm5",
            "--set",
            "training.babbling_bias=0,-0.3,0,0,0",
            "--seeds",
            "1",
            "--eval-seeds",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert "babbling bias (0.0, -0.3, 0.0, 0.0, 0.0)" in result.stdout
    assert "touching" in result.stdout and "training babbler: reach_rate" in result.stdout


def test_a_higher_hand_touches_less() -> None:
    """The rest follows the bias: lifting the babbling hand (a positive bias on the paper's
    height joint) leaves it pressing far less often than the ``cpu`` preset's downward bias."""
    training = preset("cpu").training
    down = where_the_hand_rests(training, seeds=range(2))
    up = where_the_hand_rests(
        dataclasses.replace(training, babbling_bias=(0.0, 0.0, 0.3)), range(2)
    )
    assert down.touching >= 0.9 and up.touching < 0.5, (down.describe(), up.describe())
    assert down.height_percentiles[2] < up.height_percentiles[2]
