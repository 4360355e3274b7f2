"""The protocol's outputs: ``eval.json``, ``episodes.csv``, ``table.md``, ``traces.npz`` and the
figures of Fig. 8 (:mod:`selfprior_mj.evaluation.figures`)."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np

from selfprior_mj.evaluation import figures
from selfprior_mj.evaluation.protocol import INTERVALS, POLICIES, Episode, ProtocolResult
from selfprior_mj.seeds import EVAL_SEED_BASE
from selfprior_mj.serialise import write_json, write_npz

__all__ = ["table", "write_outputs"]


_CSV_COLUMNS = (
    "policy",
    "run",
    "seed",
    "env_seed",
    "attach_step",
    "sticker_u_mm",
    "sticker_v_mm",
    "patch",
    "hand",
    "reached",
    "time_to_touch",
    "reached_quickly",
    "removed",
    "time_to_removal",
    "on_grid",
    "closest_mm",
    "longest_in_reach",
    "reversals",
    "near_reversals",
    "exits_from_reach",
    "returns_next_step",
    "start_on_arm",
    "efe_before_attach",
    "efe_while_attached",
    "efe_after_removal",
)


def _csv_row(episode: Episode) -> dict:
    m = episode.metrics
    row = {key: m.get(key) for key in _CSV_COLUMNS} | {
        "policy": episode.policy,
        "run": episode.run or "",
    }
    u, v = m["sticker"] if m["sticker"] is not None else (None, None)
    row["sticker_u_mm"] = None if u is None else round(1e3 * u, 3)
    row["sticker_v_mm"] = None if v is None else round(1e3 * v, 3)
    return {key: "" if value is None else value for key, value in row.items()}


def _stacked(episodes: list[Episode]) -> dict[str, np.ndarray]:
    if not episodes:
        return {}
    traces = [e.trace for e in episodes]
    arrays = {
        name: np.stack([getattr(t, name) for t in traces])
        for name in ("hand", "sticker", "attached", "distance", "on_grid")
    }
    if all(t.touching is not None for t in traces):
        arrays["touching"] = np.stack([t.touching for t in traces])
    for term in dict.fromkeys(term for t in traces for term in t.efe):
        nan = np.full(len(traces[0].attached), np.nan)
        arrays[f"efe_{term}"] = np.stack([t.efe.get(term, nan) for t in traces])
    arrays["seed"] = np.array([e.seed for e in episodes])
    arrays["run"] = np.array([e.run or "" for e in episodes])
    return arrays


def _pct(rate: dict) -> str:
    return f"{rate['k']}/{rate['n']} ({100 * rate['rate']:.0f}%)" if rate["n"] else "-"


def _touch_time(summary: dict, window: int) -> str:
    median = summary["median_time_to_touch"]
    return f"> {window}" if median is None else f"{median:g}"


def table(result: ProtocolResult) -> str:
    """The per-run table in Markdown: for each run, the agent's reach, removal, reach within
    ``quick_window`` and median time to touch, and its phantom's rates; then the pooled agent
    (with the interval over runs when there are several), the phantom and the baselines; the
    pooled rows say "actions sampled" where the agent (and so its phantom) samples q(a|s)."""
    c = result.config
    quick = c.quick_window
    head = (
        f"| run | reach | removal | reach ≤ {quick} steps | median time to touch | "
        f"phantom reach | phantom removal | phantom reach ≤ {quick} |\n"
        "|---|---:|---:|---:|---:|---:|---:|---:|"
    )
    phantom = result.per_run("phantom")
    rows = []
    for run, s in result.per_run().items():
        p = phantom.get(run)
        rows.append(
            f"| {run} | {_pct(s['reach_rate'])} | {_pct(s['removal_rate'])} | "
            f"{_pct(s['quick_reach_rate'])} | {_touch_time(s, c.reach_window)} | "
            + (
                f"{_pct(p['reach_rate'])} | {_pct(p['removal_rate'])} | "
                f"{_pct(p['quick_reach_rate'])} |"
                if p
                else "- | - | - |"
            )
        )
    summary = result.summary()
    for policy in POLICIES:
        if policy not in summary:
            continue
        s = summary[policy]
        cells = []
        for rate in ("reach_rate", "removal_rate", "quick_reach_rate"):
            cell = _pct(s[rate])
            spread = s[rate].get("over_runs")
            if spread and spread["ci"]:
                low, high = spread["ci"]
                cell += f", {100 * low:.0f}–{100 * high:.0f}% over runs"
            cells.append(cell)
        sampling = "" if c.deterministic else ", actions sampled"
        name = {
            "agent": f"**all runs**{sampling}",
            "sampled": "all runs, actions sampled",
            "phantom": f"all runs, phantom{sampling}",
        }.get(policy, policy)
        rows.append(f"| {name} | {' | '.join(cells)} | {_touch_time(s, c.reach_window)} | | | |")
    return "\n".join([head, *rows, *_patch_table(result)])


def _patch_table(result: ProtocolResult) -> list[str]:
    """On a body whose stickers went on several patches: each policy's reach, removal, reach
    within ``quick_window`` and median time to touch by the sticker's patch (no lines else)."""
    c = result.config
    by_policy = {policy: result.per_patch(policy) for policy in POLICIES}
    by_policy = {policy: rows for policy, rows in by_policy.items() if rows}
    if not by_policy:
        return []
    head = (
        f"| by the sticker's patch | episodes | reach | removal | reach ≤ {c.quick_window} steps "
        "| median time to touch |"
    )
    lines = ["", head, "|---|---:|---:|---:|---:|---:|"]
    for policy, patches in by_policy.items():
        for patch, s in patches.items():
            lines.append(
                f"| {policy}, {patch} | {s['reach_rate']['n']} | {_pct(s['reach_rate'])} | "
                f"{_pct(s['removal_rate'])} | {_pct(s['quick_reach_rate'])} | "
                f"{_touch_time(s, c.reach_window)} |"
            )
    return lines


def write_outputs(result: ProtocolResult, out_dir: str | Path) -> dict[str, Path]:
    """Writes the protocol's outputs into ``out_dir`` (created if needed); returns their paths.

    - ``eval.json``: the config, the intervals used, aggregates per policy, per run and (on a
      body with several patches) per sticker patch, and every episode's metrics;
    - ``episodes.csv``: one row per episode per policy;
    - ``table.md``: the per-run table (:func:`table`);
    - ``traces.npz``: the per-step arrays of every episode (``agent_*``, ``sampled_*``,
      ``phantom_*``, ``random_*``, ``babbler_*``);
    - ``fig8a_tactile.png``, ``fig8b_efe.png``, ``removal_times.png``, ``time_to_touch.png``,
      ``per_run_rates.png``: see :mod:`selfprior_mj.evaluation.figures`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    c = result.config
    paths = {
        "json": out / "eval.json",
        "csv": out / "episodes.csv",
        "table": out / "table.md",
        "traces": out / "traces.npz",
        "fig8a": out / "fig8a_tactile.png",
        "fig8b": out / "fig8b_efe.png",
        "removal_times": out / "removal_times.png",
        "time_to_touch": out / "time_to_touch.png",
        "per_run_rates": out / "per_run_rates.png",
    }
    report = {
        "protocol": "sticker reaching, the paper's continuous experiment (§4.2, Fig. 8)",
        "config": dataclasses.asdict(c) | {"task": result.task, "eval_seed_base": EVAL_SEED_BASE},
        "intervals": f"{100 * c.confidence:g}% {INTERVALS}; {c.bootstrap} bootstrap resamples",
        "runs": result.sources or {name: name for name in result.runs},
        "geometry": result.geometry,
        "aggregates": result.summary(),
        "per_run": result.per_run(),
        "per_run_phantom": result.per_run("phantom"),
        "per_patch": {policy: result.per_patch(policy) for policy in POLICIES},
        "episodes": [{"policy": e.policy, "run": e.run, **e.metrics} for e in result.episodes],
        "files": {key: path.name for key, path in paths.items()},
    }
    write_json(paths["json"], report)
    with paths["csv"].open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=_CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(_csv_row(e) for e in result.episodes)
    paths["table"].write_text(table(result) + "\n")
    arrays = {}
    for policy in POLICIES:
        arrays |= {f"{policy}_{k}": v for k, v in _stacked(result.of(policy)).items()}
    write_npz(paths["traces"], arrays)
    figures.plot_tactile_strip(result, paths["fig8a"])
    figures.plot_efe(result, paths["fig8b"])
    figures.plot_removal_times(result, paths["removal_times"])
    figures.plot_time_to_touch(result, paths["time_to_touch"])
    figures.plot_per_run_rates(result, paths["per_run_rates"])
    return paths
