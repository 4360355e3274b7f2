r"""Figures of the continuous experiment's evaluation, styled after the paper's Fig. 8 (§4.2).

- :func:`plot_tactile_strip`: Fig. 8a, tactile frames at several times after the sticker goes
  on, in grey (black = no touch, white = full touch), with the hand as a red circle and the
  sticker as a blue circle at their grid positions and true radii (the conventions of
  :class:`selfprior_mj.render.frames.TactilePanel`: ``u`` along the sticker's patch (the
  forearm on the one-patch bodies) to the right, ``v`` across it upwards, the workspace margin
  drawn in mid-grey around the grid).
- :func:`plot_efe`: Fig. 8b, the agent's expected free energy over time, mean +- std over all
  episodes of all runs, aligned at attachment (left) and at removal (right).
- :func:`plot_removal_times`: when the hand first touched and when it removed the sticker,
  agent against the random baseline, as fractions of each policy's episodes.
- :func:`plot_time_to_touch`: the cumulative fraction of episodes touched, for every policy.
- :func:`plot_per_run_rates`: each training run's reach, removal and quick reach with their
  intervals, beside its phantom, the pooled rate over runs and the controls'. A result is a
  distribution over training seeds; this is the figure that shows it.

Each takes a :class:`~selfprior_mj.evaluation.protocol.ProtocolResult` and writes one PNG.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

if TYPE_CHECKING:
    from selfprior_mj.evaluation.protocol import Episode, ProtocolResult

__all__ = [
    "plot_efe",
    "plot_per_run_rates",
    "plot_removal_times",
    "plot_tactile_strip",
    "plot_time_to_touch",
]

_HAND, _STICKER, _SURROUND = "#e6281e", "#286eff", "#6e6e6e"
_AGENT, _RANDOM = "tab:orange", "tab:grey"
_COLOURS = {"agent": _AGENT, "phantom": "tab:purple", "babbler": "tab:green", "random": _RANDOM}
"""One colour per protocol policy (``selfprior_mj.evaluation.protocol.POLICIES``)."""


def _save(fig: plt.Figure, path: str | Path) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def _showcase(result: ProtocolResult) -> Episode | None:
    """The episode Fig. 8a shows: the first agent episode that removed the sticker, else the
    first that touched it, else the first agent (or random) episode with tactile frames."""
    pool = [e for e in result.of("agent") + result.of("random") if e.trace.tactile is not None]
    for key in ("removed", "reached"):
        chosen = next((e for e in pool if e.policy == "agent" and e.metrics[key]), None)
        if chosen is not None:
            return chosen
    return pool[0] if pool else None


def strip_times(episode: Episode, frames: int, reach_window: int) -> list[int]:
    """Steps after attachment to show: evenly from 0 to removal (the last frame shows the skin
    without the sticker), or to the end of the reach window when it stayed on."""
    trace, removed = episode.trace, episode.metrics["time_to_removal"]
    end = removed if removed is not None else min(reach_window, trace.steps - trace.attach_step)
    return sorted({int(s) for s in np.rint(np.linspace(0, end, frames))})


def plot_tactile_strip(
    result: ProtocolResult, path: str | Path, frames: int = 6, columns: int = 3
) -> Path:
    """Fig. 8a: tactile frames after attachment with hand (red) and sticker (blue) markers."""
    episode = _showcase(result)
    geometry = result.geometry
    if episode is None or not geometry:
        fig, axis = plt.subplots(figsize=(6, 1.5))
        axis.axis("off")
        axis.text(0.5, 0.5, "no tactile frames were recorded", ha="center", va="center")
        return _save(fig, path)
    trace = episode.trace
    times = strip_times(episode, frames, result.config.reach_window)
    size = (
        geometry["patches"][trace.patch]
        if trace.patch in geometry.get("patches", {})
        else geometry
    )
    along, across = (1e3 * x for x in size["grid_size"])
    # The hand's centre stays within the workspace margin of the grid: show its whole disk.
    margin = 1e3 * (geometry["workspace_margin"] + geometry["hand_radius"])
    rows = -(-len(times) // columns)
    fig, axes = plt.subplots(
        rows,
        columns,
        figsize=(3.3 * columns, 1.75 * rows + 0.5),
        squeeze=False,
        constrained_layout=True,
    )
    for axis in axes.flat[len(times) :]:
        axis.axis("off")
    for axis, since in zip(axes.flat, times, strict=False):
        t = trace.attach_step + since
        axis.set_facecolor(_SURROUND)
        axis.imshow(
            trace.tactile[t].T,
            cmap="gray",
            vmin=0,
            vmax=255,
            origin="lower",
            extent=(0, along, 0, across),
            interpolation="nearest",
        )
        u, v, w = 1e3 * trace.hand[t]
        axis.add_patch(
            plt.Circle((u, v), 1e3 * geometry["hand_radius"], fill=False, color=_HAND, lw=1.2)
        )
        if trace.attached[t]:
            su, sv = 1e3 * trace.sticker[t]
            radius = 1e3 * geometry["sticker_radius"]
            axis.add_patch(plt.Circle((su, sv), radius, fill=False, color=_STICKER, lw=1.2))
        axis.set_xlim(-margin, along + margin)
        axis.set_ylim(-margin, across + margin)
        axis.set_aspect("equal")
        axis.tick_params(labelsize=6)
        state = "sticker on" if trace.attached[t] else "sticker off"
        axis.set_title(f"t = {since:+d}  ({state}, hand {w:.1f} mm up)", fontsize=8)
    removed = episode.metrics["time_to_removal"]
    who = "agent" if episode.policy == "agent" else "random policy"
    run = f"{episode.run}, " if episode.run else ""
    fig.suptitle(
        f"Tactile frames after the sticker goes on (the paper's Fig. 8a): {who} ({run}eval seed "
        f"{episode.seed}), "
        + (f"removed at t = +{removed}" if removed is not None else "not removed"),
        fontsize=9,
    )
    patch = (trace.patch or "tactile").removeprefix("tactile").strip("_")
    surface = patch.replace("_", " ") or "forearm"
    fig.supxlabel(f"along the {surface} u (mm)", fontsize=8)
    fig.supylabel("across v (mm)", fontsize=8)
    return _save(fig, path)


def _band(axis: plt.Axes, x: np.ndarray, values: np.ndarray, colour: str, label: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # columns with no episode: NaN
        mean, std = np.nanmean(values, axis=0), np.nanstd(values, axis=0)
    axis.plot(x, mean, color=colour, lw=1.5, label=label)
    axis.fill_between(x, mean - std, mean + std, color=colour, alpha=0.25, lw=0)


def plot_efe(
    result: ProtocolResult,
    path: str | Path,
    term: str = "total",
    around_removal: tuple[int, int] = (50, 50),
) -> Path:
    """Fig. 8b: the agent's EFE (``term``, default the total) over time, mean +- std over all
    runs x seeds; left aligned at attachment (t = 0), right at removal (episodes that removed
    the sticker only), ``around_removal`` steps before and after it."""
    episodes = [e for e in result.of("agent") if term in e.trace.efe]
    fig, (left, right) = plt.subplots(
        1, 2, figsize=(11, 3.6), sharey=True, constrained_layout=True
    )
    fig.suptitle(
        f"Expected free energy over time (the paper's Fig. 8b): mean ± std over "
        f"{len(episodes)} agent episodes ({len(result.runs)} run(s) × "
        f"{len(result.config.seeds)} seeds)",
        fontsize=10,
    )
    left.set_title("aligned at attachment", fontsize=9)
    right.set_title("aligned at removal", fontsize=9)
    left.set_xlabel("steps since the sticker went on")
    right.set_xlabel("steps since the sticker came off")
    left.set_ylabel(f"EFE ({term}, nats)")
    if not episodes:
        for axis in (left, right):
            axis.text(
                0.5, 0.5, "no EFE recorded", ha="center", va="center", transform=axis.transAxes
            )
        return _save(fig, path)
    attach = result.config.attach_step
    values = np.stack([e.trace.efe[term] for e in episodes])
    left.axvspan(0, values.shape[1] - 1 - attach, color=_STICKER, alpha=0.07, lw=0)
    _band(left, np.arange(values.shape[1]) - attach, values, _AGENT, "agent")
    left.axvline(0, color=_STICKER, lw=1, ls="--", label="sticker on")
    before, after = around_removal
    removed = [e for e in episodes if e.metrics["time_to_removal"] is not None]
    if removed:
        window = np.full((len(removed), before + after + 1), np.nan)
        for row, e in zip(window, removed, strict=True):
            at = attach + e.metrics["time_to_removal"]
            lo, hi = max(0, at - before), min(len(e.trace.efe[term]), at + after + 1)
            row[lo - (at - before) : hi - (at - before)] = e.trace.efe[term][lo:hi]
        right.axvspan(-before, 0, color=_STICKER, alpha=0.07, lw=0)
        _band(right, np.arange(-before, after + 1), window, _AGENT, f"agent ({len(removed)})")
        right.axvline(0, color="tab:green", lw=1, ls="--", label="sticker off")
        right.legend(fontsize=8, loc="best")
    else:
        right.set_xticks([])
        right.text(
            0.5,
            0.5,
            "no agent episode removed the sticker",
            ha="center",
            va="center",
            transform=right.transAxes,
        )
    left.legend(fontsize=8, loc="best")
    return _save(fig, path)


def plot_removal_times(result: ProtocolResult, path: str | Path, bins: int = 20) -> Path:
    """Histograms of the time to first touch and to removal, the agent against its controls
    (phantom, training babbler, random), each bar a fraction of that policy's episodes (the
    rest never touched / removed)."""
    window = result.config.reach_window
    edges = np.linspace(0, window, bins + 1)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4), sharey=True, constrained_layout=True)
    for axis, key, title in zip(
        axes,
        ("time_to_touch", "time_to_removal"),
        ("time to first touch", "time to removal"),
        strict=True,
    ):
        for policy, colour in _COLOURS.items():
            episodes = result.of(policy)
            if not episodes:
                continue
            times = [e.metrics[key] for e in episodes if e.metrics[key] is not None]
            axis.hist(
                times,
                bins=edges,
                weights=np.full(len(times), 1 / len(episodes)),
                color=colour,
                alpha=0.45,
                label=f"{policy}: {len(times)} of {len(episodes)}",
            )
        axis.set_title(title, fontsize=9)
        axis.set_xlabel("steps after the sticker went on")
        axis.set_xlim(0, window)
        axis.legend(fontsize=8)
    axes[0].set_ylabel("fraction of episodes")
    fig.suptitle(
        f"Touch and removal within {window} steps of attachment: the agent and its controls",
        fontsize=10,
    )
    return _save(fig, path)


def plot_time_to_touch(result: ProtocolResult, path: str | Path) -> Path:
    """The distribution of the time to first touch: for each policy, the fraction of its
    episodes that have touched the sticker by each step after attachment (a cumulative curve;
    where it ends is the reach rate, how fast it rises is how goal-directed the touch is). The
    dotted line marks the protocol's ``quick_window``."""
    window = result.config.reach_window
    steps = np.arange(window + 1)
    fig, axis = plt.subplots(figsize=(6.4, 3.6), constrained_layout=True)
    for policy, colour in _COLOURS.items():
        episodes = result.of(policy)
        if not episodes:
            continue
        times = np.array(
            [
                e.metrics["time_to_touch"]
                for e in episodes
                if e.metrics["time_to_touch"] is not None
            ]
        )
        touched = (times[None, :] <= steps[:, None]).sum(1) / len(episodes)
        runs = len({e.run for e in episodes if e.run is not None})
        label = f"{policy} ({len(episodes)} episodes" + (f", {runs} runs)" if runs else ")")
        axis.step(steps, touched, where="post", color=colour, lw=1.5, label=label)
    axis.axvline(result.config.quick_window, color="k", lw=0.8, ls=":")
    axis.set_xlim(0, window)
    axis.set_ylim(0, 1)
    axis.set_xlabel("steps after the sticker went on")
    axis.set_ylabel("fraction of episodes touched")
    axis.set_title("Time to first touch, the agent and its controls", fontsize=10)
    axis.legend(fontsize=8, loc="lower right")
    return _save(fig, path)


def plot_per_run_rates(result: ProtocolResult, path: str | Path) -> Path:
    """Each training run's rates, one panel per rate (reach, removal, reach within the
    protocol's ``quick_window``): the agent's rate on the evaluation seeds with its interval
    (``ProtocolResult.per_run``), its phantom's rate beside it, the pooled rate over runs with
    its interval over runs (the band, :func:`~selfprior_mj.evaluation.protocol.bootstrap_over_runs`)
    and the controls' rates on the same seeds (the training babbler dashed, unbiased random
    dotted)."""
    quick = result.config.quick_window
    rates = {
        "reach_rate": "reach",
        "removal_rate": "removal",
        "quick_reach_rate": f"reach within {quick} steps",
    }
    agent, phantom = result.per_run(), result.per_run("phantom")
    runs = list(agent)
    summary = result.summary()
    x = np.arange(len(runs))
    fig, axes = plt.subplots(
        1,
        len(rates),
        figsize=(2.2 + 1.6 * len(rates) + 0.35 * len(runs), 3.4),
        sharey=True,
        constrained_layout=True,
    )
    for axis, (rate, title) in zip(np.atleast_1d(axes), rates.items(), strict=True):
        pooled = summary.get("agent", {}).get(rate)
        if pooled is not None:
            spread = pooled.get("over_runs")
            if spread and spread["ci"]:
                axis.axhspan(*spread["ci"], color=_AGENT, alpha=0.15, lw=0)
            axis.axhline(pooled["rate"], color=_AGENT, lw=1.0, label="agent, pooled")
        for policy, style in (("babbler", "--"), ("random", ":")):
            if policy in summary:
                axis.axhline(
                    summary[policy][rate]["rate"],
                    color=_COLOURS[policy],
                    ls=style,
                    lw=1.2,
                    label=policy,
                )
        values = np.array([agent[run][rate]["rate"] for run in runs])
        low, high = np.array([agent[run][rate]["ci"] for run in runs]).T if runs else ([], [])
        axis.errorbar(
            x - 0.12,
            values,
            yerr=[values - low, high - values],
            fmt="o",
            color=_AGENT,
            ms=5,
            capsize=2,
            label="agent, per run",
        )
        ghosts = [run for run in runs if run in phantom]
        axis.plot(
            [runs.index(run) + 0.12 for run in ghosts],
            [phantom[run][rate]["rate"] for run in ghosts],
            "o",
            mfc="none",
            color=_COLOURS["phantom"],
            ms=5,
            label="phantom, per run",
        )
        axis.set_xticks(x, runs, rotation=60, ha="right", fontsize=7)
        axis.set_xlim(-0.6, len(runs) - 0.4)
        axis.set_ylim(-0.03, 1.03)
        axis.set_title(title, fontsize=10)
    np.atleast_1d(axes)[0].set_ylabel(f"fraction of {len(result.config.seeds)} evaluation seeds")
    np.atleast_1d(axes)[-1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    return _save(fig, path)
