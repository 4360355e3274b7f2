r"""The evaluation protocol of the paper's continuous experiment (§4.2, Fig. 8).

Every evaluation episode of the ``sticker_reach`` task starts from a random pose with no sticker.
At step ``attach_step`` (100) the task's caregiver attaches one at a random place fully on the
grid, and the episode runs on to ``episode_length`` (500) steps. Evaluation seed ``k`` runs the
environment seeded ``EVAL_SEED_BASE + k`` (never a training seed), so every policy and every run
meets the same poses and sticker places.

Per step, :func:`~selfprior_mj.evaluation.episode.run_episode` records the agent's expected free
energy (total and per term, as :class:`~selfprior_mj.policy.Agent` scores its
current state; absent for the random policy), the hand position, whether the sticker is on, the
3-D hand-sticker distance and, optionally, the tactile frame as uint8. Per episode
(:func:`episode_metrics`):

- **time to first touch**: the first step ``t - attach_step`` in ``(0, reach_window]`` at which
  the 3-D hand-sticker distance is at most ``env.task.reach_distance`` (the sum of the radii,
  10 mm), or ``None``;
- **time to removal**: the step at which the task removed the sticker (the hand stayed in reach
  for 10 consecutive steps) within the window, or ``None``;
- **reach within** ``quick_window`` (50) steps of attachment, the measure of goal-directedness
  that a babbler which rests the hand on the skin does not earn by chance as easily as reach
  within 400;
- **how the hand moved about the sticker** (why a sticker stays on): the closest 3-D distance,
  the longest run of consecutive steps in reach, the share of steps on which the hand turns
  back on its previous step (all of them, and those near the sticker), and how often a hand that
  leaves reach is back in it a step later
  (:meth:`~selfprior_mj.evaluation.episode.EpisodeTrace.contact`);
- **mean EFE** (the agent's total) before attachment, while the sticker is on, and after removal:
  Fig. 8b's claim is that EFE rises when the sticker goes on and falls back when it comes off.

Aggregates (:func:`aggregate`) pool every run and evaluation seed of a policy. Rates carry
**Wilson score** intervals; means (times, EFE, the fraction of steps over the grid) carry
**percentile bootstrap** intervals over episodes (10,000 resamples, seeded), at 95% by default.
The bootstrap resamples episodes, treating runs x seeds as exchangeable: it does not separate
the variability between training runs from that between seeds: with several runs, each rate
also carries ``over_runs``, a two-stage bootstrap that resamples the runs and then each run's
episodes (:func:`bootstrap_over_runs`), and ``per_run`` in ``eval.json`` shows each run alone.

Controls, on the same seeds (``ProtocolConfig.baselines``, ``ProtocolConfig.phantom``):

- ``random``: unbiased uniform babbling (:func:`~selfprior_mj.policy.random_policy`);
- ``babbler``: the runs' own training babbler
  (:func:`~selfprior_mj.policy.babbler_policy`), which may rest the hand on the
  skin and so touch a sticker often: the fair control for an agent trained beside it;
- ``phantom``: each agent again, with a caregiver who attaches nothing the agent can feel
  (:class:`~selfprior_mj.tasks.StickerReach` ``phantom``), scored against where the sticker
  would have gone: how often the agent's own resting and wandering "reaches".

:func:`~selfprior_mj.evaluation.report.write_outputs` writes ``eval.json``, ``episodes.csv``,
``traces.npz`` and the figures of :mod:`selfprior_mj.evaluation.figures`: Fig. 8a (tactile frames after attachment), Fig. 8b (EFE
aligned at attachment and at removal) and the histogram of removal times against the baseline.

Example:
    >>> from selfprior_mj.evaluation.protocol import ProtocolConfig, run_protocol
    >>> still = lambda env, k: (lambda time_step: [0.0, 0.0, -1.0])  # lowers the hand, stays
    >>> config = ProtocolConfig(seeds=(0, 1), attach_step=5, episode_length=30, reach_window=25)
    >>> result = run_protocol({"still": still}, config, progress=False)
    >>> sorted({e.policy for e in result.episodes})
    ['agent', 'babbler', 'phantom', 'random']
    >>> sorted(result.summary()["agent"])[:5]
    ['by_start', 'closest_mm', 'efe_after_removal', 'efe_before_attach', 'efe_while_attached']
"""

from __future__ import annotations

import dataclasses
import math
import statistics
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import dm_env
import numpy as np
from tqdm.auto import tqdm

from selfprior_mj.config import TrainingConfig, cpu
from selfprior_mj.evaluation.episode import (
    EVAL_SEED_BASE,
    EpisodeTrace,
    evaluation_env,
    home_spread_mm,
    rest_groups,
    run_episode,
)
from selfprior_mj.policy import agent_policy, babbler_policy, random_policy
from selfprior_mj.run_dir import RunDir
from selfprior_mj.training.loop import load_checkpoint

__all__ = [
    "Episode",
    "ProtocolConfig",
    "ProtocolResult",
    "aggregate",
    "babbling_of",
    "bootstrap_interval",
    "bootstrap_over_runs",
    "check_run_dir",
    "episode_metrics",
    "evaluate_runs",
    "headline",
    "run_protocol",
    "score",
    "wilson_interval",
]

MakePolicy = Callable[[dm_env.Environment, int], Callable[[dm_env.TimeStep], np.ndarray]]

POLICIES = ("agent", "sampled", "phantom", "random", "babbler")
"""The protocol's policies: the agents, and the controls of the module docstring."""

RATES = {"reach_rate": "reached", "removal_rate": "removed", "quick_reach_rate": "reached_quickly"}
"""Each pooled rate and the episode metric it counts."""

INTERVALS = (
    "rates: Wilson score interval; means (times, EFE, on-grid fraction): percentile bootstrap "
    "over episodes (runs x seeds pooled)"
)


@dataclass(frozen=True)
class ProtocolConfig:
    """The protocol's settings (all of them go into ``eval.json``).

    Arguments:
        task: Registered task name; ``None`` takes the runs' own (they must agree).
        seeds: Evaluation seeds ``k`` (environment seed ``EVAL_SEED_BASE + k``).
        attach_step: Step at which the caregiver attaches the sticker.
        episode_length: Steps per episode.
        reach_window: Touch and removal count only within this many steps of attachment.
        quick_window: ``reached_quickly``: touch within this many steps of attachment.
        baselines: Also run the unbiased random policy and the training babbler on the same
            seeds.
        phantom: Also run each agent with a phantom sticker (see the module docstring).
        deterministic: The agent acts with its mean action (no exploration noise).
        sampled: Also run each agent sampling its actions from q(a|s), as it acts in training
            (Appendix A.2.3: the policy network outputs a Gaussian "and samples from this
            distribution"), as the policy ``sampled``; the samples are seeded by the
            evaluation seed.
        record_tactile: Keep every tactile frame (uint8, 2.4 kB a step) for Fig. 8a.
        confidence: Level of the intervals.
        bootstrap: Bootstrap resamples.
    """

    task: str | None = None
    seeds: tuple[int, ...] = tuple(range(16))
    attach_step: int = 100
    episode_length: int = 500
    reach_window: int = 400
    quick_window: int = 50
    baselines: bool = True
    phantom: bool = True
    deterministic: bool = True
    sampled: bool = False
    record_tactile: bool = True
    confidence: float = 0.95
    bootstrap: int = 10_000

    def __post_init__(self) -> None:
        object.__setattr__(self, "seeds", tuple(int(k) for k in self.seeds))
        if not self.seeds:
            raise ValueError("the protocol needs at least one evaluation seed")
        if self.attach_step < 0 or self.attach_step >= self.episode_length:
            raise ValueError(
                f"attach_step must lie in [0, episode_length = {self.episode_length}), "
                f"got {self.attach_step}"
            )
        if self.reach_window < 1:
            raise ValueError(f"reach_window must be at least 1 step, got {self.reach_window}")
        if self.quick_window < 1:
            raise ValueError(f"quick_window must be at least 1 step, got {self.quick_window}")
        if not 0 < self.confidence < 1:
            raise ValueError(f"confidence must lie in (0, 1), got {self.confidence}")


@dataclass
class Episode:
    """One evaluation episode: which policy (``agent``, ``phantom``, ``random`` or ``babbler``)
    and run (``None`` for the baselines), the step-by-step trace and the metrics of
    :func:`episode_metrics`."""

    policy: str
    run: str | None
    trace: EpisodeTrace
    metrics: dict

    @property
    def seed(self) -> int:
        return self.trace.seed


# -- per episode -----------------------------------------------------------------------------


def _mean(values: np.ndarray) -> float | None:
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if len(finite) else None


def episode_metrics(trace: EpisodeTrace, reach_window: int = 400, quick_window: int = 50) -> dict:
    """The per-episode metrics of the protocol (see the module docstring).

    Returns ``seed``, ``attach_step``, ``sticker`` (``(u, v)`` in m where it went on, or
    ``None``), ``patch`` (the sticker's) and ``hand`` (the one the trace follows: the hand that
    reached, when one did), ``reached``, ``time_to_touch``, ``reached_quickly`` (touch within
    ``quick_window`` steps), ``removed``, ``time_to_removal`` (steps after
    attachment or ``None``), ``on_grid`` (fraction of steps ending with the hand over the grid),
    ``start_on_arm`` (whether the hand touched the arm at the first observation showing the
    sticker, ``None`` without attachment: §4.2's agent reached "even when the right hand was not
    initially touching the arm"), ``closest_mm``, ``longest_in_reach``, ``reversals``,
    ``near_reversals``, ``exits_from_reach`` and ``returns_next_step``
    (:meth:`~selfprior_mj.evaluation.episode.EpisodeTrace.contact`), ``hand_at_attach_mm`` and
    ``hand_at_end_mm`` (:meth:`~selfprior_mj.evaluation.episode.EpisodeTrace.places`), and
    ``efe_before_attach``, ``efe_while_attached``, ``efe_after_removal``: the mean
    total EFE over the observations of each phase (``None`` when the policy scores no EFE or the
    phase never happens). After removal means from the first observation without the sticker on.
    """
    outcome = trace.outcome(reach_window)
    contact = trace.contact(reach_window)
    steps = np.arange(len(trace.attached))
    attach = trace.attach_step
    on = np.flatnonzero(trace.attached)
    sticker = trace.sticker[on[0]].tolist() if len(on) else None
    before = steps < attach if attach is not None else np.ones_like(trace.attached)
    off_after = ~trace.attached & (steps > (attach if attach is not None else len(steps)))
    after = np.zeros_like(trace.attached)
    if off_after.any():
        after[np.flatnonzero(off_after)[0] :] = True
    total = trace.efe.get("total")
    efe = {
        name: _mean(total[mask]) if total is not None else None
        for name, mask in (
            ("efe_before_attach", before),
            ("efe_while_attached", trace.attached),
            ("efe_after_removal", after),
        )
    }
    return {
        "seed": trace.seed,
        "env_seed": EVAL_SEED_BASE + trace.seed,
        "attach_step": attach,
        "sticker": sticker,
        "patch": trace.patch,
        "hand": trace.hand_name,
        "reached": outcome["reached_at"] is not None,
        "time_to_touch": outcome["reached_at"],
        "reached_quickly": (
            outcome["reached_at"] is not None and outcome["reached_at"] <= quick_window
        ),
        "removed": outcome["removed_at"] is not None,
        "time_to_removal": outcome["removed_at"],
        "on_grid": float(trace.on_grid[1:].mean()) if trace.steps else 0.0,
        **contact,
        **trace.places(reach_window),
        "start_on_arm": (
            bool(trace.touching[on[0]]) if len(on) and trace.touching is not None else None
        ),
        **efe,
    }


# -- intervals and aggregates ------------------------------------------------------------------


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial rate; ``(0, 1)`` when ``n`` is 0.

    Example:
        >>> [round(x, 3) for x in wilson_interval(3, 10)]
        [0.108, 0.603]
    """
    if n == 0:
        return 0.0, 1.0
    z = statistics.NormalDist().inv_cdf(0.5 + confidence / 2)
    p = successes / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z / denominator * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def bootstrap_interval(
    values: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
    resamples: int = 10_000,
    seed: int = 0,
) -> tuple[float, float] | None:
    """Percentile bootstrap interval of the mean (``None`` for no values; a point for one)."""
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        return None
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, len(values), (resamples, len(values)))].mean(axis=1)
    low, high = np.quantile(means, [(1 - confidence) / 2, (1 + confidence) / 2])
    return float(low), float(high)


def bootstrap_over_runs(
    groups: Sequence[Sequence[bool]],
    confidence: float = 0.95,
    resamples: int = 10_000,
    seed: int = 0,
) -> tuple[float, float] | None:
    """Two-stage percentile bootstrap of a pooled rate over training runs: each resample draws
    the runs with replacement and then, within each run drawn, its episodes with replacement, so
    the interval includes the spread between training seeds as well as between episodes
    (``None`` for no runs).

    >>> low, high = bootstrap_over_runs([[True] * 8, [False] * 8])
    >>> low, high
    (0.0, 1.0)
    >>> [round(x, 2) for x in bootstrap_over_runs([[True] * 7 + [False]] * 4)]
    [0.75, 0.97]
    """
    groups = [np.asarray(g, dtype=float) for g in groups if len(g)]
    if not groups:
        return None
    rng = np.random.default_rng(seed)
    sizes = np.array([len(g) for g in groups])
    runs = rng.integers(0, len(groups), (resamples, len(groups)))
    pooled = np.empty(resamples)
    for i, drawn in enumerate(runs):
        hits = sum(groups[r][rng.integers(0, sizes[r], sizes[r])].sum() for r in drawn)
        pooled[i] = hits / sizes[drawn].sum()
    low, high = np.quantile(pooled, [(1 - confidence) / 2, (1 + confidence) / 2])
    return float(low), float(high)


def _censored_median(times: list[int | None]) -> float | None:
    """Median of times where ``None`` (never) counts as later than every time; ``None`` when
    the median episode never got there."""
    values = sorted(math.inf if t is None else float(t) for t in times)
    if not values:
        return None
    median = float(np.median(values))
    return median if math.isfinite(median) else None


def _rate(flags: list[bool], confidence: float) -> dict:
    k, n = int(sum(flags)), len(flags)
    return {
        "rate": k / n if n else None,
        "ci": list(wilson_interval(k, n, confidence)),
        "k": k,
        "n": n,
    }


def _stat(values: list[float | None], confidence: float, resamples: int) -> dict:
    finite = [float(v) for v in values if v is not None and math.isfinite(v)]
    interval = bootstrap_interval(finite, confidence, resamples)
    return {
        "mean": float(np.mean(finite)) if finite else None,
        "median": float(np.median(finite)) if finite else None,
        "std": float(np.std(finite)) if finite else None,
        "ci": list(interval) if interval else None,
        "n": len(finite),
    }


def aggregate(
    metrics: Sequence[dict],
    reach_window: int = 400,
    confidence: float = 0.95,
    resamples: int = 10_000,
) -> dict:
    """Rates and means over episodes, each with its interval (Wilson for rates, percentile
    bootstrap of the mean otherwise; see the module docstring).

    ``time_to_touch`` and ``time_to_removal`` are over the episodes where it happened;
    ``time_to_removal_censored`` counts the others as ``reach_window`` (a restricted mean, fair
    between policies that remove stickers at different rates); ``median_time_to_touch`` is the
    median over all episodes, the never-touched counted as later than any (``None``: the median
    episode never touched). ``quick_reach_rate``: touch within the protocol's
    ``quick_window``. ``by_start`` gives the reach and
    removal rates of the episodes whose hand touched the arm when the sticker appeared
    (``on_arm``) and of the others (``off_arm``). Where the hand rests: ``home_spread_mm``, the
    median distance of the hand at attachment from the episodes' median place
    (:func:`~selfprior_mj.evaluation.episode.home_spread_mm`), and ``unreached_rest_groups``,
    the 6 mm groups the never-reached episodes end in
    (:func:`~selfprior_mj.evaluation.episode.rest_groups`). A policy has its place per run:
    read these in ``per_run``; pooled over runs they mix the runs' places. How the hand
    dithers at the sticker: ``near_reversals`` (a mean over episodes) and ``returns_next_step``,
    the share of all exits from reach, pooled, that were back in reach one step later.
    """

    def stat(values: list[float | None]) -> dict:
        return _stat(values, confidence, resamples)

    exits = sum(m.get("exits_from_reach", 0) for m in metrics)
    returns = sum(m.get("returns_next_step", 0) for m in metrics)

    def rates(group: list[dict]) -> dict:
        return {
            "reach_rate": _rate([m["reached"] for m in group], confidence),
            "removal_rate": _rate([m["removed"] for m in group], confidence),
        }

    return {
        "episodes": len(metrics),
        **{
            rate: _rate([bool(m.get(flag)) for m in metrics], confidence)
            for rate, flag in RATES.items()
        },
        "median_time_to_touch": _censored_median([m["time_to_touch"] for m in metrics]),
        "time_to_touch": stat([m["time_to_touch"] for m in metrics]),
        "time_to_removal": stat([m["time_to_removal"] for m in metrics]),
        "time_to_removal_censored": stat(
            [m["time_to_removal"] if m["removed"] else reach_window for m in metrics]
        ),
        "on_grid": stat([m["on_grid"] for m in metrics]),
        "closest_mm": stat([m.get("closest_mm") for m in metrics]),
        "reversals": stat([m.get("reversals") for m in metrics]),
        "near_reversals": stat([m.get("near_reversals") for m in metrics]),
        "returns_next_step": _rate([True] * returns + [False] * (exits - returns), confidence),
        "home_spread_mm": home_spread_mm(
            [m["hand_at_attach_mm"] for m in metrics if m.get("hand_at_attach_mm")]
        ),
        "unreached_rest_groups": rest_groups(
            [m["hand_at_end_mm"] for m in metrics if not m["reached"] and m.get("hand_at_end_mm")]
        ),
        "by_start": {
            "on_arm": rates([m for m in metrics if m.get("start_on_arm") is True]),
            "off_arm": rates([m for m in metrics if m.get("start_on_arm") is False]),
        },
        **{
            name: stat([m[name] for m in metrics])
            for name in ("efe_before_attach", "efe_while_attached", "efe_after_removal")
        },
    }


# -- running ----------------------------------------------------------------------------------


@dataclass
class ProtocolResult:
    """What :func:`run_protocol` ran: its config, the runs' names and every episode."""

    config: ProtocolConfig
    task: str
    runs: list[str]
    episodes: list[Episode]
    geometry: dict = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)

    def of(self, policy: str, run: str | None = None) -> list[Episode]:
        """The episodes of ``policy`` (``agent`` or ``random``), of one run if given."""
        return [e for e in self.episodes if e.policy == policy and (run is None or e.run == run)]

    def summary(self) -> dict:
        """:func:`aggregate` for each policy (the agent pooled over runs x seeds). A policy of
        several runs also gets, for each rate, ``over_runs``: the interval of
        :func:`bootstrap_over_runs`, and the lowest and highest rate of a single run."""
        c = self.config
        summary = {}
        for policy in dict.fromkeys(e.policy for e in self.episodes):
            pooled = aggregate(
                [e.metrics for e in self.of(policy)], c.reach_window, c.confidence, c.bootstrap
            )
            runs = [r for r in self.runs if self.of(policy, r)]
            if len(runs) > 1:
                for rate, flag in RATES.items():
                    groups = [[bool(e.metrics[flag]) for e in self.of(policy, r)] for r in runs]
                    interval = bootstrap_over_runs(groups, c.confidence, c.bootstrap)
                    per_run = [float(np.mean(g)) for g in groups]
                    pooled[rate]["over_runs"] = {
                        "ci": list(interval) if interval else None,
                        "lowest": min(per_run),
                        "highest": max(per_run),
                        "runs": len(runs),
                    }
            summary[policy] = pooled
        return summary

    def per_patch(self, policy: str = "agent") -> dict:
        """:func:`aggregate` of ``policy``'s episodes (pooled over runs) by the skin patch the
        sticker went on, in the body's patch order; empty unless the episodes' stickers went on
        more than one patch (a body with one patch has nothing to break down)."""
        c = self.config
        episodes = self.of(policy)
        patches = dict.fromkeys(e.metrics.get("patch") for e in episodes)
        order = list(self.geometry.get("patches", {}))
        patches = sorted(patches, key=lambda p: order.index(p) if p in order else len(order))
        if len(patches) < 2:
            return {}
        return {
            patch: aggregate(
                [e.metrics for e in episodes if e.metrics.get("patch") == patch],
                c.reach_window,
                c.confidence,
                c.bootstrap,
            )
            for patch in patches
        }

    def per_run(self, policy: str = "agent") -> dict:
        """:func:`aggregate` for each run of ``policy`` (``agent`` or ``phantom``) on its own."""
        c = self.config
        return {
            run: aggregate(
                [e.metrics for e in self.of(policy, run)],
                c.reach_window,
                c.confidence,
                c.bootstrap,
            )
            for run in self.runs
            if self.of(policy, run)
        }


def _geometry(env: dm_env.Environment) -> dict:
    """The body's sizes the figures draw with: each skin patch's ``grid_size`` (m) and
    ``tactile_shape`` under ``patches``, and on a body with one patch the same two at the top
    level as well."""
    physics = env.physics
    patches = {
        patch.name: {"grid_size": list(patch.grid.size), "tactile_shape": list(patch.grid.shape)}
        for patch in physics.patches
    }
    only = next(iter(patches.values())) if len(patches) == 1 else {}
    return {
        **only,
        "patches": patches,
        "hand_radius": float(physics.hand_radius),
        "sticker_radius": float(physics.sticker_radius),
        "reach_distance": float(env.task.reach_distance(physics)),
        "workspace_margin": float(env.task.workspace_margin),
    }


def run_protocol(
    agents: Mapping[str, MakePolicy],
    config: ProtocolConfig | None = None,
    progress: bool = True,
    babbler: MakePolicy | None = None,
    sampled: Mapping[str, MakePolicy] | None = None,
) -> ProtocolResult:
    """Runs the Fig. 8 protocol (§4.2) for each agent and the configured controls.

    Arguments:
        agents: Run name -> ``make_policy(env, k)`` (``selfprior_mj.policy``); each becomes
            the ``agent`` policy of that run, and with ``config.phantom`` its ``phantom``
            policy too. A policy whose callable keeps ``expected_free_energy`` (an
            :class:`~selfprior_mj.policy.Agent` or its ``act``) has its EFE
            recorded.
        config: The protocol's settings (default :class:`ProtocolConfig`; ``config.task``
            ``None`` means ``sticker_reach``).
        progress: Show a tqdm bar over all episodes.
        babbler: ``make_policy`` of the training babbler baseline (default: the ``cpu``
            preset's babbling, :func:`~selfprior_mj.policy.babbler_policy`).
        sampled: Run name -> ``make_policy`` of the same agent sampling its actions, run as
            the policy ``sampled`` when ``config.sampled``.
    """
    config = config or ProtocolConfig()
    task = config.task or "sticker_reach"
    jobs = [("agent", name, make, False) for name, make in agents.items()]
    if config.sampled:
        if sampled is None or set(sampled) != set(agents):
            raise ValueError("config.sampled needs a sampling make_policy for every agent")
        jobs += [("sampled", name, make, False) for name, make in sampled.items()]
    if config.phantom:
        jobs += [("phantom", name, make, True) for name, make in agents.items()]
    if config.baselines:
        jobs.append(("random", None, random_policy, False))
        jobs.append(("babbler", None, babbler or babbler_policy(cpu().training), False))
    total = len(jobs) * len(config.seeds)
    episodes, geometry = [], {}
    with tqdm(total=total, desc="evaluating", unit="episode", disable=not progress) as bar:
        for policy, run, make, phantom in jobs:
            bar.set_postfix_str(f"{run} ({policy})" if run and phantom else run or policy)
            for k in config.seeds:
                env = evaluation_env(task, k, config.attach_step, config.episode_length, phantom)
                geometry = geometry or _geometry(env)
                trace = run_episode(
                    env, make(env, k), seed=k, record_tactile=config.record_tactile
                )
                metrics = episode_metrics(trace, config.reach_window, config.quick_window)
                episodes.append(Episode(policy, run, trace, metrics))
                bar.update()
    return ProtocolResult(config, task, list(agents), episodes, geometry)


def _run_names(paths: Sequence[Path]) -> list[str]:
    names = [p.resolve().name for p in paths]
    if len(set(names)) < len(names):
        names = [str(p) for p in paths]
    if len(set(names)) < len(names):
        raise ValueError(f"the same run directory is given twice: {[str(p) for p in paths]}")
    return names


def check_run_dir(path: str | Path) -> Path:
    """``path`` as a ``Path`` if it is a trained run (a directory with a checkpoint), else a
    ``FileNotFoundError`` that says which of the two it is not."""
    return RunDir(path).check_trained().root


def evaluate_runs(
    run_dirs: Sequence[str | Path],
    config: ProtocolConfig | None = None,
    progress: bool = True,
) -> ProtocolResult:
    """Loads trained runs (directories written by ``train.py``) and runs :func:`run_protocol`.

    Raises ``FileNotFoundError`` naming a directory that is missing or holds no checkpoint, and
    ``ValueError`` when the runs were trained on different tasks than ``config.task``.
    """
    config = config or ProtocolConfig()
    paths = [check_run_dir(p) for p in run_dirs]
    if not paths:
        raise ValueError("give at least one run directory")
    agents, sampled, tasks_of_runs, babblers, trainings = {}, {}, {}, {}, []
    for name, path in zip(_run_names(paths), paths, strict=True):
        run_config, model, _ = load_checkpoint(path)
        tasks_of_runs[name] = run_config.training.task
        babblers[name] = babbling_of(run_config.training)
        trainings.append(run_config.training)
        agents[name] = agent_policy(model, config.deterministic, track_efe=True)
        sampled[name] = agent_policy(model, deterministic=False, track_efe=True)
    wanted = config.task or next(iter(tasks_of_runs.values()))
    if any(task != wanted for task in tasks_of_runs.values()):
        raise ValueError(
            f"all runs must be evaluated on one task ({wanted}); their tasks: {tasks_of_runs}"
        )
    if config.baselines and len(set(babblers.values())) > 1:
        raise ValueError(
            f"the runs babbled differently in training ({babblers}), so they have no one "
            "training babbler to compare with: evaluate them separately, or without baselines"
        )
    babbler = babbler_policy(trainings[0])
    result = run_protocol(
        agents, dataclasses.replace(config, task=wanted), progress, babbler, sampled
    )
    result.sources = {name: str(path) for name, path in zip(result.runs, paths, strict=True)}
    return result


def babbling_of(training: TrainingConfig) -> tuple:
    """What makes a run's babbler: its bias (``training.babbling_bias``)."""
    return tuple(training.babbling_bias)


def score(make_policy: MakePolicy, config: ProtocolConfig | None = None) -> dict:
    """The protocol for one policy alone, without controls, phantom or tactile frames:
    :func:`aggregate` of its episodes (the periodic evaluation during training, the offline
    actor's)."""
    config = dataclasses.replace(
        config or ProtocolConfig(),
        baselines=False,
        phantom=False,
        sampled=False,
        record_tactile=False,
    )
    return run_protocol({"agent": make_policy}, config, progress=False).summary()["agent"]


def headline(summary: dict) -> dict[str, float | None]:
    """The scalar figures of an :func:`aggregate`: each rate, the median time to touch, and the
    means of the fraction of steps over the grid, the closest approach and the turning back
    (everywhere, and near the sticker).

    >>> headline({"reach_rate": {"rate": 0.5}, "median_time_to_touch": 12.0,
    ...           "on_grid": {"mean": 0.7}})
    {'reach_rate': 0.5, 'median_time_to_touch': 12.0, 'on_grid': 0.7}
    """
    out: dict[str, float | None] = {
        rate: summary[rate]["rate"] for rate in RATES if rate in summary
    }
    if "median_time_to_touch" in summary:
        out["median_time_to_touch"] = summary["median_time_to_touch"]
    for name in ("on_grid", "closest_mm", "reversals", "near_reversals"):
        if name in summary:
            out[name] = summary[name]["mean"]
    return out
