r"""Figures of the discrete experiment, styled after the paper's Figs. 4-6."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from selfprior_mj.discrete.model import DiscreteWorld

__all__ = ["plot_behaviour", "plot_self_prior"]


def _bare_hand_observations(world: DiscreteWorld) -> np.ndarray:
    """Observations a sticker-free body can produce (touch only where the hand is)."""
    return np.array([world.observation(h, 0) for h in range(world.n_positions)])


def plot_self_prior(trace: dict, world: DiscreteWorld, path: str | Path) -> Path:
    """Fig. 4: the self-prior ``C`` over time (top) and at the end of each babbling phase."""
    C, phase, names = trace["C"], trace["phase"], list(trace["phase_names"])
    bare = set(_bare_hand_observations(world).tolist())
    labels = [
        world.describe(o).replace("touch ", "").replace(", hand ", "|") for o in range(len(C[0]))
    ]
    ends = [int(np.flatnonzero(phase == names.index(p))[-1]) for p in ("babbling", "adaptation")]

    fig = plt.figure(figsize=(12, 7.5), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, height_ratios=(1.1, 1))
    top = fig.add_subplot(grid[0, :])
    image = top.imshow(
        np.log10(C.T),
        aspect="auto",
        origin="lower",
        cmap="viridis",
        interpolation="nearest",
        extent=(0, len(C), -0.5, C.shape[1] - 0.5),
    )
    fig.colorbar(image, ax=top, label="log$_{10}$ C")
    for index in np.flatnonzero(np.diff(phase)) + 1:
        top.axvline(index, color="white", lw=0.8, ls=":")
    for name in names:
        where = np.flatnonzero(phase == names.index(name))
        top.text(
            where.mean(),
            C.shape[1] - 1,
            name.replace("_", " "),
            color="white",
            ha="center",
            va="top",
            fontsize=8,
            rotation=90 if len(where) < 2000 else 0,
        )
    top.set_yticks(range(0, len(labels), 2), labels[::2], fontsize=6)
    top.set_xlabel("time step t")
    top.set_ylabel("observation (touch|hand)")
    top.set_title("Self-prior C over time (the paper's Fig. 4)")

    for column, (end, title) in enumerate(
        zip(
            ends,
            ("after babbling without a sticker", "after babbling with the sticker at 3"),
            strict=True,
        )
    ):
        axis = fig.add_subplot(grid[1, column])
        colours = ["tab:blue" if o in bare else "tab:orange" for o in range(len(labels))]
        axis.bar(range(len(labels)), C[end], color=colours)
        axis.set_xticks(range(len(labels)), labels, rotation=90, fontsize=6)
        axis.set_ylabel("C")
        axis.set_title(f"t = {end + 1}: {title}", fontsize=10)
    fig.legend(
        handles=[
            plt.Rectangle((0, 0), 1, 1, color="tab:blue"),
            plt.Rectangle((0, 0), 1, 1, color="tab:orange"),
        ],
        labels=["touch only under the hand (a bare arm)", "other touch patterns (a sticker)"],
        loc="lower center",
        ncol=2,
        bbox_to_anchor=(0.5, -0.04),
    )
    path = Path(path)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_behaviour(
    trace: dict, world: DiscreteWorld, phase_name: str, title: str, path: str | Path
) -> Path:
    """Figs. 5 and 6: hand, sticker and touch over time (top) and every policy's G (bottom)."""
    names = list(trace["phase_names"])
    steps = np.flatnonzero(trace["phase"] == names.index(phase_name))
    hand, sticker, G, policy = (trace[k][steps] for k in ("hand", "sticker", "G", "policy"))
    time = np.arange(len(steps))
    # Touch raster: white = a sensor that is on, black = a sensor that is off, grey = no sensor.
    raster = np.full((world.n_positions, len(steps)), 0.5)
    for t, (h, s) in enumerate(zip(hand, sticker, strict=True)):
        bits = world.touch_bits(int(h), world.slot_of(None if s < 0 else int(s)))
        for position, bit in zip(world.sensor_positions, bits, strict=True):
            raster[position, t] = float(bit)

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    top.imshow(
        raster,
        cmap="gray",
        vmin=0,
        vmax=1,
        aspect="auto",
        origin="lower",
        extent=(-0.5, len(steps) - 0.5, -0.5, world.n_positions - 0.5),
        interpolation="nearest",
    )
    top.plot(time, hand, color="red", lw=2.5, label="hand")
    masked = np.where(sticker >= 0, sticker, np.nan).astype(float)
    top.plot(time, masked, color="gold", lw=2.5, ls="--", label="sticker")
    top.set_yticks(range(world.n_positions))
    top.set_ylabel("position")
    top.legend(loc="upper right", fontsize=8, framealpha=0.8)
    top.set_title(title)
    bottom.scatter(
        np.repeat(time, G.shape[1]),
        G.ravel(),
        s=4,
        color="tab:green",
        alpha=0.35,
        label="candidate policies",
    )
    bottom.plot(
        time, G[time, policy], color="red", lw=1.5, marker="o", ms=3, label="selected policy"
    )
    bottom.set_xlabel("step")
    bottom.set_ylabel("expected free energy G")
    bottom.legend(loc="upper right", fontsize=8)
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
