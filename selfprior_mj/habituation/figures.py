r"""Figures and the table of the habituation protocol (:mod:`selfprior_mj.habituation.protocol`),
in the manner of the paper's Figs. 4 and 6 (§4.1) for the continuous agent.

- :func:`plot_stretch`: over the stretch, the self-prior's log-density of a visible sticker at
  the familiar and at the novel place, relative to a clean arm (the continuous Fig. 4, right,
  over time), and at each check the removal rate, the time to touch and the EFE when the
  sticker appears at each place; one line per training run.
- :func:`plot_profile`: the self-prior's relative log-density of a sticker along the arm before
  and after the stretch (the continuous Fig. 4, right).
- :func:`plot_tests`: reach and time to touch at the familiar and the novel place before and
  after the stretch (the continuous Fig. 6).
- :func:`plot_rate_sweep`: the habituation time, the self-prior's relative log-densities,
  reach at each place and where the hand rests after the stretch, against the self-prior's
  learning rate (the rate question of §5).

Each takes protocol records (the dicts :func:`~selfprior_mj.habituation.run_habituation`
returns, with a ``run`` name added) and writes one PNG; :func:`table` gives their numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from selfprior_mj.habituation.protocol import HABITUATED

__all__ = ["plot_profile", "plot_rate_sweep", "plot_stretch", "plot_tests", "summary", "table"]

_FAMILIAR, _NOVEL = "tab:red", "tab:blue"


def _save(fig: plt.Figure, path: str | Path) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def _markers(records: Sequence[dict]) -> dict[str, str]:
    """One marker per training run, in the records' order (a run's records at several rates
    share it)."""
    runs = dict.fromkeys(r["run"] for r in records)
    return {run: m for run, m in zip(runs, "osD^vP*X" * 4, strict=False)}


def _legend_runs(axis: plt.Axes, marks: dict[str, str]) -> None:
    """Empty black markers naming each training run, for ``axis``'s legend."""
    for run, mark in marks.items():
        axis.plot([], [], color="k", marker=mark, ls="", label=run)


def _check_series(record: dict, place: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    """Per check of a record: its step and the ``key`` of its test episodes at ``place``
    (``removal``: the rate; ``touch``: the median time to touch, censored at the window + 1;
    ``efe``: the mean EFE at attachment)."""
    window = record["config"]["reach_window"]
    steps, values = [], []
    for check in record["checks"]:
        episodes = check[place]
        if key == "removal":
            value = np.mean([e["removed"] for e in episodes])
        elif key == "touch":
            value = np.median(
                [e["time_to_touch"] if e["reached"] else window + 1 for e in episodes]
            )
        else:
            value = np.nanmean(
                [np.nan if e["efe_at_attach"] is None else e["efe_at_attach"] for e in episodes]
            )
        steps.append(check["step"])
        values.append(value)
    return np.asarray(steps), np.asarray(values, dtype=float)


def plot_stretch(records: Sequence[dict], path: str | Path) -> Path:
    """Four panels over the stretch's steps, one line per training run: the self-prior's
    relative log-density of a visible sticker at the familiar and the novel place; at each
    check, the removal rate and the median time to touch at each place, and the mean EFE when
    the sticker appears."""
    fig, axes = plt.subplots(4, 1, figsize=(7.5, 10.5), sharex=True)
    marks = _markers(records)
    for r in records:
        curve = r["self_prior"]
        step = np.asarray(curve["step"])
        clean = np.asarray(curve["clean"])
        axes[0].plot(step, np.asarray(curve["familiar"]) - clean, color=_FAMILIAR, lw=1.2)
        axes[0].plot(step, np.asarray(curve["novel"]) - clean, color=_NOVEL, lw=1.2, ls="--")
        for axis, key in zip(axes[1:], ("removal", "touch", "efe"), strict=True):
            for place, colour, style in (("familiar", _FAMILIAR, "-"), ("novel", _NOVEL, "--")):
                x, y = _check_series(r, place, key)
                axis.plot(x, y, color=colour, ls=style, marker=marks[r["run"]], ms=4, lw=1)
    axes[0].axhline(0, color="grey", lw=0.8)
    axes[0].plot([], [], color=_FAMILIAR, label="sticker at the familiar place")
    axes[0].plot([], [], color=_NOVEL, ls="--", label="sticker at the novel place")
    _legend_runs(axes[0], marks)
    axes[0].set_ylabel("log p(sticker) - log p(clean)\n(nats)")
    axes[0].legend(fontsize=7, ncol=2)
    axes[1].set_ylabel("removal rate\nat the checks")
    axes[1].set_ylim(-0.05, 1.05)
    axes[2].set_ylabel("median time to\ntouch (steps)")
    axes[2].set_yscale("log")
    axes[3].set_ylabel("EFE when the sticker\nappears (nats)")
    axes[3].set_xlabel("step of the stretch (sticker at the familiar place)")
    if records:
        c = records[0]["config"]
        axes[0].set_title(
            f"Habituation: {c['behaviour']} in the stretch, self-prior rate {c['online']['rate']:g}"
        )
    return _save(fig, path)


def plot_profile(records: Sequence[dict], path: str | Path) -> Path:
    """The self-prior's log-density of a visible sticker along the arm, relative to a clean
    arm, at the start and the end of the stretch; the familiar and novel places marked."""
    fig, axis = plt.subplots(figsize=(7, 3.6))
    for r in records:
        curve = r["self_prior"]
        along = 1000 * np.array([p[0] for p in r["profile_places"]])
        names = [f"profile/{i}" for i in range(len(along))]
        for index, style, name in ((0, ":", "start"), (-1, "-", "end")):
            clean = curve["clean"][index]
            values = [curve[n][index] - clean for n in names]
            axis.plot(
                along,
                values,
                ls=style,
                marker=".",
                color="k",
                lw=1,
                alpha=0.7,
                label=f"{name} of the stretch" if r is records[0] else None,
            )
    if records:
        axis.axvline(
            1000 * records[0]["places"]["familiar"][0], color=_FAMILIAR, label="familiar place"
        )
        axis.axvline(
            1000 * records[0]["places"]["novel"][0], color=_NOVEL, ls="--", label="novel place"
        )
    axis.axhline(0, color="grey", lw=0.8)
    axis.set_xlabel("sticker place along the forearm (mm)")
    axis.set_ylabel("log p(sticker) - log p(clean)\n(nats)")
    axis.legend(fontsize=8)
    axis.set_title("What the self-prior expects along the arm (one line per training run)")
    return _save(fig, path)


def summary(record: dict) -> dict:
    """The scalars of one record: for each test block and place, reach and removal rates, the
    median time to touch (censored at the reach window), the mean EFE at attachment and the
    median distance (mm) of the hand from the familiar place when the sticker goes on; the
    stretch's attachments, removals and habituation time; the relative log-densities at the
    stretch's start and end."""
    window = record["config"]["reach_window"]
    out: dict = {
        "run": record.get("run"),
        "behaviour": record["config"]["behaviour"],
        "rate": record["config"]["online"]["rate"],
    }
    for block in ("before", "after"):
        for place in ("familiar", "novel"):
            episodes = record[block][place]
            touch = [e["time_to_touch"] if e["reached"] else window + 1 for e in episodes]
            out[f"{block}/{place}/reach"] = float(np.mean([e["reached"] for e in episodes]))
            out[f"{block}/{place}/removal"] = float(np.mean([e["removed"] for e in episodes]))
            out[f"{block}/{place}/median_touch"] = float(np.median(touch))
            efe = [e["efe_at_attach"] for e in episodes if e["efe_at_attach"] is not None]
            out[f"{block}/{place}/efe_at_attach"] = float(np.mean(efe)) if efe else None
            familiar = 1000 * np.asarray(record["places"]["familiar"])
            away = [
                float(np.linalg.norm(np.asarray(e["hand_at_attach_mm"]) - familiar))
                for e in episodes
                if e.get("hand_at_attach_mm") is not None
            ]
            out[f"{block}/{place}/hand_from_familiar_mm"] = (
                float(np.median(away)) if away else None
            )
    events = record["stretch"]["attachments"]
    out["attachments"] = len(events)
    out["removed"] = sum(e["time_to_removal"] is not None for e in events)
    # Habituation is the loss of a drive: without removal at the familiar place before the
    # stretch there is none to lose, and no habituation time.
    out["drive_before"] = out["before/familiar/removal"] > HABITUATED
    out["habituation_time"] = record["habituation_time"] if out["drive_before"] else None
    curve = record["self_prior"]
    for place in ("familiar", "novel"):
        for index, when in ((0, "start"), (-1, "end")):
            out[f"log_p/{place}/{when}"] = curve[place][index] - curve["clean"][index]
    out["log_p/clean/change"] = curve["clean"][-1] - curve["clean"][0]
    return out


def plot_tests(records: Sequence[dict], path: str | Path) -> Path:
    """Reach rate and median time to touch at each place, before and after the stretch; a
    marker per training run, a bar for their mean."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    rows = [summary(r) for r in records]
    marks = _markers(records)
    groups = [
        ("before", "familiar"),
        ("after", "familiar"),
        ("before", "novel"),
        ("after", "novel"),
    ]
    x = np.arange(len(groups))
    for axis, key, label in (
        (axes[0], "reach", "reach rate"),
        (axes[1], "median_touch", "median time to touch (steps)"),
    ):
        values = np.array([[row[f"{b}/{p}/{key}"] for b, p in groups] for row in rows])
        colours = [_FAMILIAR if p == "familiar" else _NOVEL for _, p in groups]
        axis.bar(
            x, values.mean(0) if len(rows) else np.zeros(len(groups)), color=colours, alpha=0.35
        )
        for row, vals in zip(records, values, strict=True):
            axis.scatter(x, vals, marker=marks[row["run"]], color="k", s=16, label=row["run"])
        axis.set_xticks(x, [f"{p}\n{b}" for b, p in groups], fontsize=8)
        axis.set_ylabel(label)
    axes[1].set_yscale("log")
    axes[0].set_ylim(0, 1.05)
    axes[0].legend(fontsize=7)
    fig.suptitle("Reaching before and after the stretch at the familiar place")
    return _save(fig, path)


def plot_rate_sweep(records: Sequence[dict], path: str | Path) -> Path:
    """Against the self-prior's learning rate (rate 0, the frozen self-prior, drawn at the left
    edge), a marker per record: the habituation time (open markers: at no check, drawn at the
    stretch's length); the self-prior's relative log-density of the familiar and the novel
    place at the stretch's end; reach at each place after the stretch; where the hand is when a
    test sticker goes on after the stretch (its distance from the familiar place)."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    (time_axis, density_axis), (reach_axis, hand_axis) = axes
    rows = [summary(r) for r in records]
    positive = sorted({row["rate"] for row in rows if row["rate"] > 0})
    zero_at = positive[0] / 10 if positive else 1e-4
    marks = _markers(records)
    for record, row in zip(records, rows, strict=True):
        x = row["rate"] if row["rate"] > 0 else zero_at
        mark = marks[record["run"]]
        time = row["habituation_time"]
        # A run with no drive before the stretch has no habituation time to draw.
        if row["drive_before"] and time is None:
            stretch = record["config"]["stretch"]
            time_axis.scatter(x, stretch, marker=mark, facecolors="none", edgecolors="k", s=30)
        elif row["drive_before"]:
            time_axis.scatter(x, time, marker=mark, color="k", s=24)
        for place, colour in (("familiar", _FAMILIAR), ("novel", _NOVEL)):
            density_axis.scatter(x, row[f"log_p/{place}/end"], marker=mark, color=colour, s=24)
            reach_axis.scatter(x, row[f"after/{place}/reach"], marker=mark, color=colour, s=24)
        hand = [row[f"after/{p}/hand_from_familiar_mm"] for p in ("familiar", "novel")]
        hand = [h for h in hand if h is not None]
        if hand:
            hand_axis.scatter(x, np.median(hand), marker=mark, color="k", s=24)
    _legend_runs(time_axis, marks)
    time_axis.legend(fontsize=7, title="training run", title_fontsize=7)
    time_axis.set_ylabel("habituation time (steps;\nopen: none in the stretch)")
    density_axis.axhline(0, color="grey", lw=0.8)
    density_axis.set_ylabel("log p(sticker) - log p(clean)\nat the stretch's end (nats)")
    reach_axis.set_ylabel("reach rate after the stretch")
    reach_axis.set_ylim(-0.05, 1.05)
    reach_axis.scatter([], [], color=_FAMILIAR, label="familiar place")
    reach_axis.scatter([], [], color=_NOVEL, label="novel place")
    reach_axis.legend(fontsize=8)
    hand_axis.set_ylabel("hand from the familiar place when\na sticker goes on, after (mm)")
    for axis in axes[1]:
        axis.set_xscale("log")
        axis.set_xlabel("self-prior learning rate (0 at the left edge)")
    if records:
        behaviour = records[0]["config"]["behaviour"]
        fig.suptitle(f"The self-prior's learning rate ({behaviour} in the stretch)")
    return _save(fig, path)


def _fmt(x, pct: bool = False) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if pct:
        return f"{100 * x:.0f}%"
    return f"{x:.1f}" if isinstance(x, float) else str(x)


def table(records: Sequence[dict]) -> str:
    """A Markdown table, one row per record: reach, removal and median time to touch at each
    place before and after the stretch, the habituation time, and the relative log-density of
    the familiar and the novel place and the change of the clean arm's over the stretch, and
    where the hand is when a test sticker goes on (the median over both places' episodes of the
    median distance from the familiar place)."""
    head = (
        "| run | stretch | rate | familiar before → after: reach, removal (median touch) | "
        "novel before → after | habituation time | log p familiar − clean, start → end | "
        "log p novel − clean | log p clean, change | hand from the familiar place at "
        "attachment, before → after (mm) |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for record in sorted(
        records,
        key=lambda r: (
            r["config"]["behaviour"],
            r.get("run") or "",
            r["config"]["online"]["rate"],
        ),
    ):
        s = summary(record)
        cells = [str(s["run"]), s["behaviour"], f"{s['rate']:g}"]
        for place in ("familiar", "novel"):
            parts = []
            for block in ("before", "after"):
                parts.append(
                    f"{_fmt(s[f'{block}/{place}/reach'], True)}, "
                    f"{_fmt(s[f'{block}/{place}/removal'], True)} "
                    f"({_fmt(s[f'{block}/{place}/median_touch'])})"
                )
            cells.append(" → ".join(parts))
        cells.append(_fmt(s["habituation_time"]) if s["drive_before"] else "no drive")
        for place in ("familiar", "novel"):
            cells.append(f"{_fmt(s[f'log_p/{place}/start'])} → {_fmt(s[f'log_p/{place}/end'])}")
        cells.append(_fmt(s["log_p/clean/change"]))
        cells.append(
            " → ".join(
                _fmt(
                    np.median([s[f"{b}/{p}/hand_from_familiar_mm"] for p in ("familiar", "novel")])
                )
                for b in ("before", "after")
            )
        )
        lines.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"
