"""Habituation (selfprior_mj.habituation): the self-prior that learns in temporal order, the
protocol's bookkeeping of attachments, and the protocol and its command end to end on a tiny
run."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import debug_agent

from selfprior_mj import tasks
from selfprior_mj.cli import main
from selfprior_mj.config import apply_overrides, preset
from selfprior_mj.evaluation.episode import EpisodeTrace
from selfprior_mj.habituation import (
    HabituationConfig,
    OnlineSelfPrior,
    OnlineSettings,
    attachments,
    default_places,
    figures,
    habituation_time,
    run_habituation,
)
from selfprior_mj.serialise import read_json
from selfprior_mj.training.loop import train
from selfprior_mj.training.replay import Episode, Replay
from selfprior_mj.world_model import LatentState


def _states(agent, n: int, offset: float = 0.0) -> list[LatentState]:
    config = agent.config.rssm
    g = torch.Generator().manual_seed(1)
    return [
        LatentState(
            torch.randn(1, config.deterministic, generator=g) * 0.1 + offset,
            torch.randn(1, config.state_size, generator=g) * 0.1 + offset,
            torch.zeros(1, config.state_size),
            torch.ones(1, config.state_size),
        )
        for _ in range(n)
    ]


def _parameters(module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def _same(a, b) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


# -- the online self-prior ------------------------------------------------------------------------


def test_the_self_prior_comes_to_expect_what_it_lives() -> None:
    """Updated on the recent past only, the self-prior's log-density of those frames rises."""
    agent = debug_agent()
    learner = OnlineSelfPrior(
        agent,
        OnlineSettings(rate=1e-2, window=50, every=1, batch=50, behaviour=False),
        np.random.default_rng(0),
    )
    lived = _states(agent, 50, offset=1.0)
    score = LatentState.stack(lived, 0).flatten()
    with torch.no_grad():
        before = float(agent.self_prior_log_prob(score).mean())
    for _ in range(4):
        for state in lived:
            learner.observe(state)
    with torch.no_grad():
        after = float(agent.self_prior_log_prob(score).mean())
    assert learner.updates == 200
    assert after > before + 1.0, (before, after)


def test_rate_zero_freezes_the_self_prior_and_the_actor_keeps_learning() -> None:
    agent = debug_agent()
    prior, actor = _parameters(agent.self_prior), _parameters(agent.actor)
    learner = OnlineSelfPrior(
        agent, OnlineSettings(rate=0.0, window=20, every=5, batch=8), np.random.default_rng(0)
    )
    for state in _states(agent, 20):
        learner.observe(state)
    assert learner.updates == 4
    assert _same(prior, _parameters(agent.self_prior))
    assert not _same(actor, _parameters(agent.actor))


def test_without_behaviour_learning_the_actor_stays_and_the_window_forgets() -> None:
    agent = debug_agent()
    actor = _parameters(agent.actor)
    learner = OnlineSelfPrior(
        agent,
        OnlineSettings(rate=1e-3, window=7, every=3, batch=4, behaviour=False),
        np.random.default_rng(0),
    )
    states = _states(agent, 10)
    for state in states:
        learner.observe(state)
    assert _same(actor, _parameters(agent.actor))
    assert learner.updates == 3
    assert len(learner.recent().h) == 7
    assert torch.equal(learner.recent().h[0], states[3].h[0])  # the oldest three fell out
    assert agent.optimisers["self_prior"].param_groups[0]["lr"] == 1e-3
    # each step's EFE, scored under the self-prior it was lived with: 9 before the last update
    assert len(learner.efe["total"]) == 9
    learner.score()
    assert len(learner.efe["total"]) == len(learner.efe["self_prior"]) == 10


def test_with_a_replay_the_actor_imagines_from_replayed_states_as_many_as_recent_ones() -> None:
    agent = debug_agent()
    replay = Replay(4)
    rng = np.random.default_rng(0)
    for sticker in (False, True):
        replay.add(
            Episode(
                rng.integers(0, 255, (20, 80, 30), dtype=np.uint8),
                rng.uniform(-1, 1, (20, 3)).astype(np.float32),
                rng.uniform(-1, 1, (20, 3)).astype(np.float32),
                sticker=sticker,
                policy="random",
            )
        )
    learner = OnlineSelfPrior(agent, OnlineSettings(window=200), rng, replay)
    for state in _states(agent, 100):
        learner.observe(state)
    t = agent.config.training
    starts = learner._starts(learner.recent())
    assert len(starts.h) == 2 * t.batch * t.length  # 32 recent + 32 replayed
    assert torch.isfinite(starts.h).all()


@pytest.mark.parametrize(
    "settings",
    [{"rate": -1e-3}, {"rate": math.nan}, {"window": 0}, {"every": 0}, {"batch": 2.5}],
)
def test_bad_online_settings_are_refused(settings) -> None:
    with pytest.raises(ValueError):
        OnlineSettings(**settings)


# -- attachments of a long episode ------------------------------------------------------------


def _trace(attached: list[bool], distance: list[float], efe: list[float]) -> EpisodeTrace:
    n = len(attached)
    return EpisodeTrace(
        seed=0,
        attach_step=None,
        reach_distance=0.01,
        hand=np.zeros((n, 3)),
        sticker=np.zeros((n, 2)),
        attached=np.array(attached),
        distance=np.array(distance),
        on_grid=np.ones(n, bool),
        efe={"total": np.array(efe), "self_prior": -np.array(efe)},
    )


def test_attachments_time_each_touch_and_removal_from_its_own_attachment() -> None:
    """On at 2, touched at 4, gone at 6; on again at 8, never touched."""
    on = [False, False, True, True, True, True, False, False, True, True, True]
    far, near = 0.05, 0.005
    distance = [math.nan, math.nan, far, far, near, near, math.nan, math.nan, far, far, far]
    efe = [0.0, 0.0, 5.0, 4.0, 3.0, 2.0, 0.0, 0.0, 7.0, 6.0, math.nan]
    events = attachments(_trace(on, distance, efe), reach_window=400)
    assert [e["step"] for e in events] == [2, 8]
    assert events[0]["time_to_touch"] == 2 and events[0]["time_to_removal"] == 4
    assert events[1]["time_to_touch"] is None and events[1]["time_to_removal"] is None
    assert events[0]["efe"] == 5.0 and events[1]["efe"] == 7.0
    # log p of the sensations while it stayed on: -(-efe) averaged over steps 2..5
    assert events[0]["log_prob"] == pytest.approx(np.mean([5.0, 4.0, 3.0, 2.0]))
    assert events[1]["log_prob"] == pytest.approx(6.5)


def test_habituation_time_is_the_first_check_removing_at_most_half() -> None:
    def check(step: int, removed: list[bool]) -> dict:
        return {"step": step, "familiar": [{"removed": r} for r in removed], "novel": []}

    checks = [
        check(0, [True] * 4),
        check(500, [True, True, True, False]),
        check(1000, [True, False, False, True]),
    ]
    assert habituation_time(checks) == 1000
    assert habituation_time(checks[:2]) is None


# -- the protocol end to end --------------------------------------------------------------------

TINY = {
    "stretch": 60,
    "first_attach": 5,
    "reattach_after": 5,
    "trials": 1,
    "attach_step": 10,
    "episode_length": 40,
    "reach_window": 30,
    "probe_episodes": 1,
    "probe_length": 30,
    "record_every": 20,
}


def test_the_protocol_records_tests_stretch_and_self_prior_over_time(tmp_path) -> None:
    agent = debug_agent()
    config = HabituationConfig(**TINY, online=OnlineSettings(rate=1e-3, every=10, batch=16))
    record = run_habituation(agent, "sticker_reach", config, progress=False)
    assert [c["step"] for c in record["checks"]] == [0]  # check_every 500 > the stretch
    assert len(record["checks"][0]["familiar"]) == 4
    familiar, novel = default_places("sticker_reach")
    assert record["places"] == {"familiar": list(familiar), "novel": list(novel)}
    assert familiar == pytest.approx((0.025, 0.015)) and novel == pytest.approx((0.055, 0.015))
    for block in ("before", "after"):
        for place in ("familiar", "novel"):
            (episode,) = record[block][place]
            assert episode["sticker"] == pytest.approx(record["places"][place])
            assert episode["efe_at_attach"] is not None
    curve = record["self_prior"]
    assert curve["step"] == [0, 20, 40, 60]
    assert all(len(curve[k]) == 4 for k in ("familiar", "novel", "clean", "profile/7"))
    events = record["stretch"]["attachments"]
    assert events and events[0]["step"] == 5  # the babbler's
    assert record["stretch"]["updates"] == 6
    record["run"] = "tiny"
    for plot in (figures.plot_stretch, figures.plot_profile, figures.plot_tests):
        assert plot([record], tmp_path / f"{plot.__name__}.png").stat().st_size > 1000
    assert figures.plot_rate_sweep([record], tmp_path / "sweep.png").exists()
    assert figures.table([record]).count("\n") == 3


def test_the_agent_can_live_the_stretch_itself_and_checks_come_at_their_interval() -> None:
    config = HabituationConfig(
        **{**TINY, "check_every": 30, "check_trials": 1},
        behaviour="agent",
        online=OnlineSettings(rate=1e-3, every=10, batch=16),
    )
    record = run_habituation(debug_agent(), "sticker_reach", config, progress=False)
    assert [c["step"] for c in record["checks"]] == [0, 30, 60]
    assert record["config"]["behaviour"] == "agent"


def test_a_place_off_the_skin_is_refused() -> None:
    config = HabituationConfig(**TINY, familiar=(0.2, 0.015))
    with pytest.raises(ValueError, match="not fully on the grid"):
        run_habituation(debug_agent(), "sticker_reach", config, progress=False)


@pytest.mark.parametrize(
    "bad", [{"stretch": 0}, {"first_attach": 60}, {"attach_step": 40}, {"behaviour": "caregiver"}]
)
def test_bad_protocol_settings_are_refused(bad) -> None:
    with pytest.raises(ValueError):
        HabituationConfig(**{**TINY, **bad})


def test_the_command_writes_records_figures_and_table_and_keeps_done_records(
    tmp_path, capsys
) -> None:
    run = tmp_path / "tiny"
    train(apply_overrides(preset("debug"), ["training.episodes=2"]), run, seed=0, progress=False)
    out = tmp_path / "hab"
    args = ["habituate", str(run), "--out", str(out), "--rates", "0,1e-3", "--stretch", "150"]
    args += ["--trials", "1", "--every", "50", "--episode-length", "40", "--attach-step", "10"]
    args += ["--probe-episodes", "1", "--probe-length", "30", "--check-trials", "1", "--quiet"]
    assert main(args) == 0
    records = sorted((out / "records" / "tiny").glob("*.json"))
    assert [p.name for p in records] == ["babbler-rate-0.001.json", "babbler-rate-0.json"]
    record = read_json(records[1])
    assert record["config"]["online"]["rate"] == 0.0 and "git" in record
    assert record["replay_episodes"] == 2
    names = (
        "rate-sweep-babbler.png",
        "stretch-babbler-rate-0.png",
        "tests-babbler-rate-0.001.png",
    )
    for name in (*names, "table.md"):
        assert (out / name).exists(), name
    stamp = records[0].stat().st_mtime_ns
    assert main(args) == 0
    assert records[0].stat().st_mtime_ns == stamp
    assert "done, kept" in capsys.readouterr().out


def test_bad_rates_and_places_say_what_they_take(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["habituate", "x", "--out", "y", "--rates", "fast"])
    assert "comma-separated learning rates" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["habituate", "x", "--out", "y", "--familiar", "0.02"])
    assert "ALONG,ACROSS in metres" in capsys.readouterr().err


def test_the_habituation_task_options_reach_the_environment() -> None:
    env = tasks.load("sticker_reach", sticker_position=(0.025, 0.015), reattach_after=3)
    assert env.task.sticker_position == (0.025, 0.015) and env.task.reattach_after == 3


def test_a_run_that_never_removed_at_the_familiar_place_has_no_habituation_time() -> None:
    """Habituation is the loss of a drive: a run that did not remove the sticker at the familiar
    place before the stretch has none to lose, whatever its checks say."""
    from selfprior_mj.habituation import figures

    def episodes(removed: bool) -> list[dict]:
        return [
            {
                "reached": removed,
                "removed": removed,
                "time_to_touch": 3,
                "efe_at_attach": None,
                "hand_at_attach_mm": [20.0, 15.0],
            }
        ] * 2

    record = {
        "run": "r",
        "config": {"reach_window": 400, "behaviour": "babbler", "online": {"rate": 1e-3}},
        "places": {"familiar": [0.025, 0.015]},
        "stretch": {"attachments": []},
        "self_prior": {"familiar": [0.0], "novel": [0.0], "clean": [0.0]},
        "habituation_time": 0,
    }
    never = record | {
        "before": {"familiar": episodes(False), "novel": episodes(True)},
        "after": {"familiar": episodes(False), "novel": episodes(True)},
    }
    assert figures.summary(never)["habituation_time"] is None
    assert "no drive" in figures.table([never])
    lost = never | {"before": {"familiar": episodes(True), "novel": episodes(True)}}
    assert figures.summary(lost)["habituation_time"] == 0
