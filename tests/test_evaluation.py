"""The reaching protocol of the paper's Fig. 8 (§4.2): per-episode metrics against scripted
policies whose outcome is known, intervals, outputs of a tiny trained run, the command line, and
the reaching video with its live EFE trace."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import shutil

import imageio.v3 as iio
import numpy as np
import pytest
import torch
from conftest import greedy_towards_sticker
from PIL import Image

from selfprior_mj import tasks
from selfprior_mj.babbling import training_babbler
from selfprior_mj.cli import main
from selfprior_mj.config import apply_overrides, preset
from selfprior_mj.evaluation.episode import (
    EVAL_SEED_BASE,
    EpisodeTrace,
    evaluation_env,
    home_spread_mm,
    rest_groups,
    run_episode,
)
from selfprior_mj.evaluation.protocol import (
    Episode,
    ProtocolConfig,
    ProtocolResult,
    aggregate,
    bootstrap_interval,
    bootstrap_over_runs,
    episode_metrics,
    evaluate_runs,
    headline,
    run_protocol,
    score,
    wilson_interval,
)
from selfprior_mj.evaluation.report import table, write_outputs
from selfprior_mj.policy import agent_policy, babbler_policy, load_agent, random_policy
from selfprior_mj.render.frames import FrameRenderer, TracePanel
from selfprior_mj.render.video import record_episode
from selfprior_mj.training.loop import train

ATTACH, LENGTH, WINDOW = 45, 80, 35  # the hand is down on the skin 40 steps after reset
REMOVAL_STEPS = 10


def _press_and_stay(env, k):
    """Lowers the hand onto the skin and keeps it there: it never moves in the plane."""
    return lambda time_step: np.array([0.0, 0.0, -1.0])


class _Greedy:
    """A privileged scripted reacher: of the 27 actions in {-1, 0, 1}^3 it takes the one that
    brings the hand closest to the sticker (none before the sticker is on). It reports a fake EFE:
    50 with no sticker, 50 + the distance in mm with one."""

    def __init__(self, env) -> None:
        self.env = env
        self.expected_free_energy: dict[str, float] = {}

    def __call__(self, time_step) -> np.ndarray:
        task, physics = self.env.task, self.env.physics
        distance = task.hand_to_sticker_distance(physics)
        total = 50.0 if math.isnan(distance) else 50.0 + 1e3 * distance
        self.expected_free_energy = {"total": total, "self_prior": 1.0}
        return greedy_towards_sticker(self.env)


def _config(**changes) -> ProtocolConfig:
    base = {"attach_step": ATTACH, "episode_length": LENGTH, "reach_window": WINDOW}
    return ProtocolConfig(**(base | changes))


# -- per-episode metrics against scripted policies -----------------------------------------------


def test_a_still_hand_touches_only_a_sticker_that_lands_under_it() -> None:
    """Where the sticker lands within reach of the resting hand (eval seed 33 of 30-35), the touch
    comes one step after attachment and removal ten steps after it; elsewhere neither does."""
    seeds = range(30, 36)
    result = run_protocol(
        {"still": _press_and_stay},
        _config(seeds=seeds, baselines=False, phantom=False),
        progress=False,
    )
    assert [e.seed for e in result.episodes] == list(seeds)
    touched = []
    for episode in result.episodes:
        # Independently: replay the episode to attachment and measure the distance there.
        env = evaluation_env("sticker_reach", episode.seed, ATTACH, LENGTH)
        env.reset()
        for _ in range(ATTACH):
            env.step([0.0, 0.0, -1.0])
        hand, sticker = env.physics.hand_position(), env.physics.sticker_position()
        assert hand[2] == pytest.approx(0.0)
        within = np.hypot(*(hand[:2] - sticker)) <= env.task.reach_distance(env.physics)
        m = episode.metrics
        assert m["env_seed"] == EVAL_SEED_BASE + episode.seed
        assert m["sticker"] == pytest.approx(sticker.tolist())
        assert m["reached"] == m["removed"] == within
        assert m["time_to_touch"] == (1 if within else None)
        assert m["time_to_removal"] == (REMOVAL_STEPS if within else None)
        assert m["efe_before_attach"] is None and episode.trace.efe == {}
        trace = episode.trace
        assert trace.steps == LENGTH and trace.tactile.dtype == np.uint8
        assert not trace.attached[:ATTACH].any() and trace.attached[ATTACH]
        assert np.isnan(trace.distance[:ATTACH]).all() and np.isnan(trace.sticker[:ATTACH]).all()
        touched += [episode.seed] if within else []
    assert 0 < len(touched) < len(seeds)  # both outcomes are checked (seed 33 touches)


def test_on_the_whole_infant_the_trace_follows_the_nearest_hand_on_the_stickers_patch() -> None:
    """Two hands, five patches: the trace's hand is the one nearest the sticker where it came
    closest, in the sticker's patch frame, so its distance there is the task's, and no step has
    that hand nearer than the task's nearest one; over-the-patch and touch are that hand's."""
    followed = set()
    for k in range(6):
        env = evaluation_env("sticker_reach_infant", k, attach_step=3, episode_length=25)
        rng = np.random.default_rng(k)
        trace = run_episode(env, lambda _, rng=rng: rng.uniform(-1, 1, 10), seed=k)
        physics = env.physics
        grid = physics.patch(trace.patch).grid
        assert trace.patch == physics.sticker_patch and trace.hand_name in physics.hands
        on = trace.attached
        gap = np.linalg.norm(trace.hand[on] - np.c_[trace.sticker[on], np.zeros(on.sum())], axis=1)
        closest = int(np.nanargmin(trace.distance))
        assert gap.min() == pytest.approx(trace.distance[closest], abs=1e-9)
        assert (gap >= trace.distance[on] - 1e-9).all()
        assert trace.on_grid.tolist() == [grid.contains(u, v) for u, v, _ in trace.hand]
        assert trace.touching.tolist() == [
            grid.touches(p, physics.hand_radius) for p in trace.hand
        ]
        assert episode_metrics(trace)["hand"] == trace.hand_name
        followed.add(trace.hand_name)
    assert followed == set(physics.hands)  # either hand can be the one followed


def test_a_greedy_reacher_touches_when_an_independent_replay_says_and_removes_ten_steps_on() -> (
    None
):
    seeds = range(4)
    result = run_protocol(
        {"greedy": lambda env, k: _Greedy(env)}, _config(seeds=seeds), progress=False
    )
    for episode in result.of("agent"):
        env = evaluation_env("sticker_reach", episode.seed, ATTACH, LENGTH)
        policy, time_step, expected = _Greedy(env), env.reset(), None
        while not time_step.last() and expected is None:
            time_step = env.step(policy(time_step))
            since = env.task.time - ATTACH
            distance = env.task.hand_to_sticker_distance(env.physics)
            if 0 < since <= WINDOW and distance <= env.task.reach_distance(env.physics):
                expected = since
        m = episode.metrics
        assert expected is not None and m["time_to_touch"] == expected
        assert m["time_to_removal"] == expected + REMOVAL_STEPS - 1  # it stays on the sticker
        # The fake EFE: 50 without a sticker, more while it is on.
        assert m["efe_before_attach"] == m["efe_after_removal"] == 50.0
        assert m["efe_while_attached"] > 50.0
        efe = episode.trace.efe
        assert set(efe) == {"total", "self_prior"} and len(efe["total"]) == LENGTH + 1
        # Aligned: the EFE after acting on observation t is the one scored at its distance.
        distance = episode.trace.distance[:-1]
        reported = np.where(np.isnan(distance), 50.0, 50.0 + 1e3 * distance)
        assert np.isnan(efe["total"][-1]) and np.allclose(efe["total"][:-1], reported)
    assert all(e.trace.efe == {} for e in result.of("random"))
    summary = result.summary()
    assert summary["agent"]["removal_rate"]["rate"] == 1.0
    assert summary["random"]["efe_while_attached"]["n"] == 0


def test_a_phantom_sticker_goes_where_the_real_one_would_and_is_never_felt() -> None:
    """The phantom caregiver draws the same place at the same time; the greedy reacher (which
    reads the true state) reaches and "removes" it on the real one's schedule, and a hand that
    stays still feels exactly what it feels in an episode without any sticker."""
    seeds = range(4)
    config = _config(seeds=seeds, baselines=False)
    result = run_protocol({"greedy": lambda env, k: _Greedy(env)}, config, progress=False)
    for real, phantom in zip(result.of("agent"), result.of("phantom"), strict=True):
        assert real.seed == phantom.seed and phantom.run == "greedy"
        np.testing.assert_array_equal(real.trace.attached, phantom.trace.attached)
        for key in ("sticker", "time_to_touch", "time_to_removal", "reached_quickly"):
            assert real.metrics[key] == phantom.metrics[key], key
    still = run_protocol({"still": _press_and_stay}, config, progress=False)
    for episode in still.of("phantom"):
        env = tasks.load("sticker_reach", seed=EVAL_SEED_BASE + episode.seed, attach_step=None)
        frames = [env.reset().observation["tactile"]]
        frames += [env.step([0.0, 0.0, -1.0]).observation["tactile"] for _ in range(LENGTH)]
        np.testing.assert_array_equal(episode.trace.tactile, np.rint(255 * np.stack(frames)))
        assert episode.trace.attached[ATTACH] and not np.isnan(episode.trace.distance[ATTACH])
    for real, phantom in zip(still.of("agent"), still.of("phantom"), strict=True):
        # The real sticker lights taxels from attachment on; before it, the two are one episode.
        np.testing.assert_array_equal(real.trace.tactile[:ATTACH], phantom.trace.tactile[:ATTACH])
        lit = real.trace.tactile[ATTACH:].astype(int) - phantom.trace.tactile[ATTACH:]
        assert (lit.reshape(len(lit), -1).max(1) == 255).all()


def test_the_training_babbler_is_the_runs_own_and_rests_the_hand_on_the_skin() -> None:
    """The babbler baseline acts as the run's training babbler with the evaluation seed, and
    the ``cpu`` preset's keeps the hand lower than unbiased random actions do."""
    training = preset("cpu").training
    env = evaluation_env("sticker_reach", 0, ATTACH, LENGTH)
    ours, theirs = (
        babbler_policy(training)(env, 0),
        training_babbler(training, env.action_spec(), EVAL_SEED_BASE),
    )
    time_step = env.reset()
    for _ in range(5):
        np.testing.assert_array_equal(ours(time_step), theirs(time_step))
    result = run_protocol({}, _config(seeds=range(4)), progress=False)
    heights = {
        p: np.median([e.trace.hand[:, 2] for e in result.of(p)]) for p in ("random", "babbler")
    }
    assert heights["babbler"] < 0.5 * heights["random"]


def test_the_interval_over_runs_widens_when_training_seeds_disagree() -> None:
    """Two-stage bootstrap: runs that all reach 6 of 8 give about the episodes' interval; half
    the runs at 8/8 and half at 4/8 (the same pooled 75%) give a wider one."""
    alike = bootstrap_over_runs([[True] * 6 + [False] * 2] * 8)
    split = bootstrap_over_runs([[True] * 8] * 4 + [[True] * 4 + [False] * 4] * 4)
    low, high = wilson_interval(48, 64)
    assert alike[0] < 0.75 < alike[1] and abs((alike[1] - alike[0]) - (high - low)) < 0.06
    assert split[0] < 0.75 < split[1] and split[1] - split[0] > alike[1] - alike[0] + 0.03
    assert bootstrap_over_runs([]) is None


def _trace(hand_u_mm: list[float], attach_step: int | None = 1) -> EpisodeTrace:
    """A hand moving along u (mm) by the given path, a sticker from ``attach_step`` on at
    u = 12 mm, v = 0, never removed; reach 10 mm."""
    hand = np.zeros((len(hand_u_mm), 3))
    hand[:, 0] = np.asarray(hand_u_mm) / 1000
    attached = np.arange(len(hand)) >= (len(hand) if attach_step is None else attach_step)
    sticker = np.where(attached[:, None], [0.012, 0.0], np.nan)
    distance = np.where(attached, np.abs(hand[:, 0] - 0.012), np.nan)
    return EpisodeTrace(
        seed=0,
        attach_step=attach_step,
        reach_distance=0.010,
        hand=hand,
        sticker=sticker,
        attached=attached,
        distance=distance,
        on_grid=np.ones(len(hand), dtype=bool),
    )


def test_a_body_with_several_patches_is_also_reported_by_the_stickers_patch() -> None:
    """Stickers on two patches: the torso's reached at once, the forearm's never; the per-patch
    aggregates and the table's extra rows split them, per policy, and a one-patch result has no
    such rows."""
    reaching, staying_away = [0, 6, 12, 12, 12, 12], [40] * 6

    def episodes(patch: str, path: list[float], policy: str) -> list[Episode]:
        trace = dataclasses.replace(_trace(path), patch=patch)
        metrics = episode_metrics(trace, reach_window=5, quick_window=2)
        return [Episode(policy, "run" if policy == "agent" else None, trace, metrics)] * 3

    config = ProtocolConfig(seeds=range(3), reach_window=5, quick_window=2)
    geometry = {"patches": {"tactile_torso": {}, "tactile_left_forearm": {}}}
    result = ProtocolResult(
        config,
        "sticker_reach_infant",
        ["run"],
        episodes("tactile_left_forearm", staying_away, "agent")
        + episodes("tactile_torso", reaching, "agent")
        + episodes("tactile_torso", staying_away, "babbler"),
        geometry,
    )
    by_patch = result.per_patch()
    assert list(by_patch) == ["tactile_torso", "tactile_left_forearm"]  # the body's order
    assert by_patch["tactile_torso"]["reach_rate"]["rate"] == 1.0
    assert by_patch["tactile_left_forearm"]["reach_rate"]["rate"] == 0.0
    assert result.per_patch("babbler") == {}  # its stickers all went on one patch
    rows = table(result).splitlines()
    assert "| agent, tactile_torso | 3 | 3/3 (100%) |" in "\n".join(rows)
    assert any(r.startswith("| agent, tactile_left_forearm | 3 | 0/3 (0%)") for r in rows)
    one_patch = dataclasses.replace(result, episodes=result.of("agent")[3:])
    assert one_patch.per_patch() == {} and "by the sticker's patch" not in table(one_patch)


def test_contact_tells_a_dithering_hand_from_one_that_settles_beside_the_sticker() -> None:
    """The parking seen in trained agents: 7 mm steps back and forth, in reach (5 mm) on one step
    and out (12 mm) on the next, so the 10 steps of removal never come in a row."""
    dither = _trace([0, 0, 7, 0, 7, 0, 7, 0, 7, 0, 7, 0])
    assert dither.outcome(10) == {"reached_at": 1, "removed_at": None}
    # every step of the window turns back but the first, whose previous step was no move
    # Every exit from reach (out at 3, 5, 7, 9) is back in reach a step later; the exit at 11
    # has no step after it in the window and is not counted.
    assert dither.contact(10) == {
        "closest_mm": pytest.approx(5.0),
        "longest_in_reach": 1,
        "reversals": pytest.approx(9 / 10),
        "near_reversals": pytest.approx(9 / 10),
        "exits_from_reach": 4,
        "returns_next_step": 4,
    }
    # Sliding in and staying: 12, 11, 10.5 mm away, then in reach for the 8 steps left.
    settle = _trace([0, 0, 1, 1.5, 3, 4, 5, 5, 5, 5, 5, 5])
    assert settle.outcome(10) == {"reached_at": 3, "removed_at": None}
    assert settle.contact(10) == {
        "closest_mm": pytest.approx(7.0),
        "longest_in_reach": 8,
        "reversals": 0.0,
        "near_reversals": 0.0,
        "exits_from_reach": 0,
        "returns_next_step": 0,
    }
    # The window bounds them all: 3 steps after attachment the hand has only just come in reach.
    assert settle.contact(3) == {
        "closest_mm": pytest.approx(9.0),
        "longest_in_reach": 1,
        "reversals": 0.0,
        "near_reversals": 0.0,
        "exits_from_reach": 0,
        "returns_next_step": 0,
    }
    assert _trace([0, 0, 0], attach_step=None).contact(10)["reversals"] is None


def test_contact_counts_the_dither_near_the_sticker_apart_from_the_dither_elsewhere() -> None:
    """The same back-and-forth 35-42 mm from the sticker turns back as often, but never within
    twice the reach distance (20 mm), so it is no dither at the sticker; a touch that moves on
    exits reach once and does not come back."""
    far = _trace([-30, -30, -23, -30, -23, -30, -23, -30, -23, -30, -23, -30])
    assert far.contact(10)["reversals"] == pytest.approx(9 / 10)
    assert far.contact(10)["near_reversals"] is None
    assert far.contact(10)["exits_from_reach"] == 0
    # Near but out of reach (12 <-> 17 mm): the dither at the sticker, with no touch to leave.
    hover = _trace([0, 0, -5, 0, -5, 0, -5, 0, -5, 0, -5, 0])
    assert hover.contact(10)["near_reversals"] == pytest.approx(9 / 10)
    assert hover.contact(10)["exits_from_reach"] == 0
    # Passing through: in reach at steps 5 to 8 (7, 6, 2, 8 mm from it), then on and away.
    through = _trace([0, 0, 0, 0, 0, 5, 6, 10, 20, 30, 40, 50])
    assert through.contact(10) == {
        "closest_mm": pytest.approx(2.0),
        "longest_in_reach": 4,
        "reversals": 0.0,
        "near_reversals": 0.0,
        "exits_from_reach": 1,
        "returns_next_step": 0,
    }


def test_places_and_rest_groups_find_where_a_hand_comes_to_rest() -> None:
    """A trained actor parks the hand in one or two places whatever the sticker's: the hand's
    position at attachment and at the window's end, and the groups those ends fall in."""
    settle = _trace([0, 0, 1, 1.5, 3, 4, 5, 5, 5, 5, 5, 5])
    assert settle.places(10) == {"hand_at_attach_mm": [0.0, 0.0], "hand_at_end_mm": [5.0, 0.0]}
    assert settle.places(3)["hand_at_end_mm"] == [3.0, 0.0]  # attached at 1: the window ends at 4
    assert _trace([0, 0], attach_step=None).places(10)["hand_at_end_mm"] is None
    ends = [(50, 9), (49, 8), (51, 10), (10, 14), (11, 14), (80, 2)]
    assert rest_groups(ends) == [3, 2, 1]
    assert rest_groups(ends, radius_mm=0.5) == [1] * 6
    assert rest_groups([]) == []
    assert home_spread_mm([(9, 13), (9, 14), (10, 13), (40, 40)]) == pytest.approx(math.sqrt(0.5))
    assert math.isnan(home_spread_mm([]))


def test_scoring_one_policy_is_the_protocols_aggregate_of_it() -> None:
    """The periodic evaluation scores a policy with the protocol's own metrics: ``score`` of
    the random policy equals the protocol's aggregate of its ``random`` control on the same
    seeds, and ``headline`` keeps its scalars."""
    config = ProtocolConfig(seeds=range(3), attach_step=10, episode_length=40, reach_window=30)
    alone = score(random_policy, config)
    result = run_protocol({}, config, progress=False)
    assert alone == result.summary()["random"]
    line = headline(alone)
    assert line["reach_rate"] == alone["reach_rate"]["rate"]
    assert line["on_grid"] == pytest.approx(
        np.mean([e.metrics["on_grid"] for e in result.of("random")])
    )
    assert episode_metrics(result.episodes[0].trace, 30) == result.episodes[0].metrics


def test_episodes_split_by_where_the_hand_was_when_the_sticker_appeared() -> None:
    """The ablation's "start on / off the arm": ``start_on_arm`` is whether the hand touched the
    arm at the first frame showing the sticker (read here from the tactile frame the skin gives
    without the sticker at that step), and ``by_start`` partitions the episodes' rates by it."""
    seeds = range(8)
    expected = []
    for k in seeds:
        env = evaluation_env("sticker_reach", k, ATTACH, LENGTH)
        env.reset()
        for _ in range(ATTACH):
            env.step(np.zeros(3))
        expected.append(bool(env.physics.tactile(sticker_on=False).any()))
    still = lambda env, k: lambda time_step: np.zeros(3)
    result = run_protocol(
        {"still": still}, _config(seeds=seeds, baselines=False, phantom=False), False
    )
    assert [e.metrics["start_on_arm"] for e in result.episodes] == expected
    assert 0 < sum(expected) < len(expected), "the seeds should start both on and off the arm"
    by_start = result.summary()["agent"]["by_start"]
    assert by_start["on_arm"]["reach_rate"]["n"] == sum(expected)
    assert by_start["off_arm"]["reach_rate"]["n"] == len(expected) - sum(expected)
    reached_on = sum(e.metrics["reached"] for e in result.episodes if e.metrics["start_on_arm"])
    assert by_start["on_arm"]["reach_rate"]["k"] == reached_on


# -- intervals ------------------------------------------------------------------------------------


def test_intervals_contain_their_point_estimates() -> None:
    low, high = wilson_interval(3, 10)
    assert low == pytest.approx(0.1078, abs=1e-4) and high == pytest.approx(0.6032, abs=1e-4)
    # Coverage: the 95% Wilson interval holds the true rate in about 95% of seeded binomial
    # samples at the sizes the protocol uses (the Wald interval, a wrong formula here, covers
    # p = 0.1 in 16 trials about 80% of the time).
    rng = np.random.default_rng(0)
    for p, n in ((0.3, 20), (0.1, 16), (0.85, 16)):
        covered = [
            wilson_interval(int(k), n)[0] <= p <= wilson_interval(int(k), n)[1]
            for k in rng.binomial(n, p, 4000)
        ]
        assert 0.92 <= np.mean(covered) <= 0.99, (p, n)
    rng = np.random.default_rng(1)
    values = rng.exponential(30.0, 25)
    low, high = bootstrap_interval(values)
    assert low < values.mean() < high
    assert bootstrap_interval([]) is None and bootstrap_interval([4.0]) == (4.0, 4.0)
    metrics = [
        {
            "reached": bool(r),
            "time_to_touch": int(t) if r else None,
            "removed": bool(r and t < 200),
            "time_to_removal": int(t) + 9 if r and t < 200 else None,
            "on_grid": float(g),
            "efe_before_attach": float(e),
            "efe_while_attached": float(e) + 10,
            "efe_after_removal": None,
            "hand_at_attach_mm": [9.0 + float(g), 14.0],
            "hand_at_end_mm": [50.0, 9.0] if r else [50.0 + 20 * float(g > 0.5), 9.0],
            "exits_from_reach": 3 if r else 0,
            "returns_next_step": 2 if r else 0,
        }
        for r, t, g, e in zip(
            rng.random(20) < 0.6,
            rng.integers(1, 300, 20),
            rng.random(20),
            rng.normal(50, 5, 20),
            strict=True,
        )
    ]
    summary = aggregate(metrics, reach_window=400)
    unreached = [m for m in metrics if not m["reached"]]
    far = sum(m["hand_at_end_mm"][0] > 60 for m in unreached)
    groups = sorted([n for n in (len(unreached) - far, far) if n], reverse=True)
    assert summary.pop("unreached_rest_groups") == groups
    assert 0 < summary.pop("home_spread_mm") <= 0.5  # all at attachment within 1 mm along u
    # Never touched counts as later than any touch: the median of all 20 episodes.
    times = sorted(m["time_to_touch"] if m["reached"] else math.inf for m in metrics)
    expected = (times[9] + times[10]) / 2
    assert summary.pop("median_time_to_touch") == (expected if math.isfinite(expected) else None)
    stats = dict(summary) | {
        f"{start}/{rate}": stat
        for start, rates in summary.pop("by_start").items()
        for rate, stat in rates.items()
    }
    for name, stat in stats.items():
        if name in ("episodes", "by_start") or stat.get("n") == 0:
            continue
        value = stat.get("rate", stat.get("mean"))
        assert stat["ci"][0] <= value <= stat["ci"][1], name
    assert summary["efe_after_removal"] == {
        "mean": None,
        "median": None,
        "std": None,
        "ci": None,
        "n": 0,
    }
    assert summary["time_to_removal_censored"]["n"] == 20
    # the exits from reach are pooled over episodes, not averaged per episode
    reached = sum(m["reached"] for m in metrics)
    assert (summary["returns_next_step"]["k"], summary["returns_next_step"]["n"]) == (
        2 * reached,
        3 * reached,
    )


# -- a tiny trained run: outputs, command line, video ------------------------------------------


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    """A debug-preset run of 2 episodes (about a second)."""
    run = tmp_path_factory.mktemp("runs") / "tiny"
    train(apply_overrides(preset("debug"), ["training.episodes=2"]), run, seed=0, progress=False)
    return run


def test_runs_pool_into_the_protocols_outputs(trained_run, tmp_path) -> None:
    second = tmp_path / "tiny2"
    shutil.copytree(trained_run, second)
    config = ProtocolConfig(seeds=(0, 1), attach_step=10, episode_length=40, reach_window=30)
    result = evaluate_runs([trained_run, second], config, progress=False)
    assert result.runs == ["tiny", "tiny2"] and result.task == "sticker_reach"
    assert len(result.of("agent")) == 4 and len(result.of("random")) == 2
    for episode in result.of("agent"):
        total = episode.trace.efe["total"]
        assert np.isfinite(total[:-1]).all() and "self_prior" in episode.trace.efe
        assert episode.metrics["efe_before_attach"] is not None
    paths = write_outputs(result, tmp_path / "out")
    report = json.loads(paths["json"].read_text())
    assert report["config"]["attach_step"] == 10 and report["config"]["seeds"] == [0, 1]
    assert "Wilson" in report["intervals"] and "bootstrap" in report["intervals"]
    assert set(report["aggregates"]) == {"agent", "phantom", "random", "babbler"}
    assert set(report["per_run"]) == set(report["per_run_phantom"]) == {"tiny", "tiny2"}
    assert report["aggregates"]["agent"]["episodes"] == 4 and len(report["episodes"]) == 12
    # Two runs: every rate of the agent carries the interval over runs.
    assert report["aggregates"]["agent"]["reach_rate"]["over_runs"]["runs"] == 2
    assert "over_runs" not in report["aggregates"]["random"]["reach_rate"]
    rows = list(csv.DictReader(paths["csv"].open()))
    policies = ["agent"] * 4 + ["phantom"] * 4 + ["random"] * 2 + ["babbler"] * 2
    assert [r["policy"] for r in rows] == policies
    assert [r["run"] for r in rows[:8]] == ["tiny", "tiny", "tiny2", "tiny2"] * 2
    assert rows[0]["efe_before_attach"] != "" and rows[-1]["efe_before_attach"] == ""
    # The copy has the same weights: the same episodes, the same metrics.
    assert rows[0] | {"run": ""} == rows[2] | {"run": ""}
    traces = np.load(paths["traces"])
    assert traces["agent_attached"].shape == (4, 41) and traces["random_hand"].shape == (2, 41, 3)
    assert "agent_efe_total" in traces and "random_efe_total" not in traces
    assert traces["babbler_hand"].shape == (2, 41, 3) and "phantom_efe_total" in traces
    table = paths["table"].read_text().splitlines()
    assert [line.split(" | ")[0] for line in table[2:]] == [
        "| tiny",
        "| tiny2",
        "| **all runs**",
        "| all runs, phantom",
        "| random",
        "| babbler",
    ]
    for key in ("fig8a", "fig8b", "removal_times", "time_to_touch", "per_run_rates"):
        with Image.open(paths[key]) as image:
            assert image.format == "PNG" and min(image.size) > 200


def test_sampled_actions_are_seeded_by_the_evaluation_seed(trained_run) -> None:
    """Sampled evaluation (the policy samples q(a|s), Appendix A.2.3) is reproducible per seed,
    differs from the mean action, and leaves torch's global random stream alone."""
    model = load_agent(trained_run).model
    mean = agent_policy(model)
    sampled = agent_policy(model, deterministic=False)
    seeds = range(2)
    torch.manual_seed(123)
    before = torch.rand(1)
    config = ProtocolConfig(seeds=seeds, attach_step=5, episode_length=30, reach_window=20)
    first = score(sampled, config)
    torch.manual_seed(123)
    assert torch.equal(torch.rand(1), before)  # the global stream did not move

    def hands(policy):
        out = []
        for k in seeds:
            env = evaluation_env("sticker_reach", k, attach_step=5, episode_length=30)
            act, time_step, path = policy(env, k), env.reset(), []
            while not time_step.last():
                time_step = env.step(act(time_step))
                path.append(env.physics.hand_position().copy())
            out.append(np.array(path))
        return out

    again, other = hands(sampled), hands(sampled)
    assert all(np.array_equal(a, b) for a, b in zip(again, other, strict=True))
    assert not all(np.allclose(a, b) for a, b in zip(again, hands(mean), strict=True))
    assert first == score(sampled, config)


def test_the_table_says_when_the_agent_samples_its_actions(trained_run) -> None:
    from selfprior_mj.evaluation.report import table

    config = ProtocolConfig(
        seeds=(0,), attach_step=5, episode_length=20, reach_window=15, baselines=False
    )
    for deterministic, agent_row, phantom_row in [
        (True, "| **all runs** |", "| all runs, phantom |"),
        (False, "| **all runs**, actions sampled |", "| all runs, phantom, actions sampled |"),
    ]:
        config = dataclasses.replace(config, deterministic=deterministic)
        rows = table(evaluate_runs([trained_run], config, progress=False)).splitlines()
        assert any(r.startswith(agent_row) for r in rows)
        assert any(r.startswith(phantom_row) for r in rows)


def test_the_evaluate_command_runs_and_fails_cleanly(trained_run, tmp_path, capsys) -> None:
    out = tmp_path / "eval"
    argv = ["evaluate", str(trained_run), "--seeds", "1", "--attach-step", "5"]
    argv += ["--episode-length", "20", "--out", str(out), "--quiet", "--first-seed", "1000"]
    code = main([*argv, "--no-baselines", "--no-phantom"])
    printed = capsys.readouterr().out
    assert code == 0 and "agent" in printed and "random" not in printed
    assert "phantom" not in printed and "babbler" not in printed
    assert "closest to the sticker" in printed and "turning back on" in printed
    assert {p.name for p in out.iterdir()} >= {"eval.json", "episodes.csv", "fig8b_efe.png"}
    report = json.loads((out / "eval.json").read_text())
    assert report["config"]["reach_window"] == 15 and report["config"]["seeds"] == [1000]
    assert [e["env_seed"] for e in report["episodes"]] == [EVAL_SEED_BASE + 1000]
    missing = tmp_path / "no-such-run"
    assert main(["evaluate", str(missing), "--out", str(tmp_path / "x")]) == 2
    assert f"run directory {missing} does not exist" in capsys.readouterr().err
    assert main(["evaluate", str(tmp_path), "--out", str(tmp_path / "x")]) == 2
    assert "no checkpoint.pt" in capsys.readouterr().err
    assert main(["evaluate", str(trained_run), "--seeds", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--seeds" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_the_reaching_video_carries_a_live_efe_trace(trained_run, tmp_path) -> None:
    agent = load_agent(trained_run)
    env = evaluation_env("sticker_reach", 0, attach_step=5, episode_length=20)
    path = tmp_path / "reach.mp4"
    summary = record_episode(
        env,
        agent.act,
        path,
        size=96,
        progress=False,
        trace=lambda: agent.expected_free_energy["total"],
    )
    with FrameRenderer(env.physics, size=96) as frames:
        height, width = frames.height, frames.width
    assert summary["frame_shape"] == (height + 112, width, 3)
    video = iio.imread(path, index=None)
    assert video.shape == (21, height + 112, width, 3)
    trace = np.array(summary["trace"])
    assert np.isfinite(trace[:-1]).all() and np.isnan(trace[-1])
    # The strip under the frame shows the orange curve.
    strip = video[-1, height:].astype(int)
    assert (np.abs(strip - [255, 170, 40]).sum(-1) < 60).any()
    code = main(
        ["video", "--run", str(trained_run), "--steps", "12", "--attach-step", "4"]
        + ["--size", "96", "--out", str(tmp_path / "cli.mp4")]
    )
    assert code == 0 and iio.imread(tmp_path / "cli.mp4", index=None).shape[1] == height + 112
    assert main(["video", "--run", str(tmp_path / "nope"), "--out", str(tmp_path / "n.mp4")]) == 2


def test_the_trace_panel_draws_the_curve_and_the_events() -> None:
    panel = TracePanel(320, 100, steps=50)
    assert panel.height == 112  # a multiple of 16
    values = np.r_[np.linspace(40.0, 80.0, 30), np.nan]
    image = np.asarray(panel.draw(values, attached_at=10, removed_at=25)).astype(int)

    def has(colour):
        return bool((np.abs(image - colour).sum(-1) < 30).any())

    assert has([255, 170, 40]) and has([40, 110, 255]) and has([60, 200, 90])
    blank = np.asarray(panel.draw(np.array([np.nan]))).astype(int)
    assert not (np.abs(blank - [255, 170, 40]).sum(-1) < 30).any()
