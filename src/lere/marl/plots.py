"""Learning curves and 3D trajectory plots (matplotlib), written atomically as PNG."""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lere.io import atomic_write_bytes

__all__ = ["plot_learning_curve", "plot_trajectories"]


def _figure() -> Any:
    import matplotlib.pyplot as plt  # the user's backend: the ``lere`` command picks Agg for itself

    return plt


def _save(fig: Any, path: str | os.PathLike[str]) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    _figure().close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (the first points average what exists so far)."""
    c = np.cumsum(np.insert(y, 0, 0.0))
    idx = np.arange(1, y.size + 1)
    lo = np.maximum(idx - window, 0)
    return (c[idx] - c[lo]) / (idx - lo)


def plot_learning_curve(history: Sequence[Mapping[str, Any]], path: str | os.PathLike[str],
                        evaluations: Sequence[Mapping[str, Any]] = (), title: str = "") -> None:
    """S_ep and PER_ep per training episode (raw and a 10-episode moving average) and the periodic
    evaluations on the fixed test seeds."""
    if not history:
        raise ValueError("history is empty: nothing to plot")
    plt = _figure()
    ep = np.array([h["episode"] for h in history], dtype=float)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, key, label in ((axes[0], "S_ep", "S_ep [bit/s/Hz]"), (axes[1], "PER_ep", "PER_ep [-]")):
        y = np.array([h[key] for h in history], dtype=float)
        ax.plot(ep, y, color="0.75", lw=0.8, label="train episode")
        ax.plot(ep, _smooth(y, 10), color="C0", lw=1.6, label="train, 10-ep. mean")
        if evaluations:
            ex = [e["episode"] for e in evaluations]
            ax.plot(ex, [e[f"{key}_mean"] for e in evaluations], "o-", color="C3", ms=4, label="test seeds")
        ax.set_xlabel("episode")
        ax.xaxis.get_major_locator().set_params(integer=True)  # no "1.5 episodes" ticks on short runs
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    _save(fig, path)


TRAJECTORY_PANELS = 4
"""test episodes one trajectory figure shows (one 3-D panel each)"""


def plot_trajectories(episodes: Mapping[str, np.ndarray] | Sequence[Mapping[str, np.ndarray]],
                      path: str | os.PathLike[str], title: str = "", labels: Sequence[str] = ()) -> None:
    """Realized paths (solid, a dot per slot) and commanded targets (x markers, no line, so that neither hides the
    other) per UAV, with the UEs on the ground: one 3-D panel per episode (the first :data:`TRAJECTORY_PANELS`),
    each an ``EpisodeRecord.arrays`` mapping, titled by ``labels``; one legend below the panels."""
    from matplotlib.lines import Line2D

    plt = _figure()
    shown = [episodes] if isinstance(episodes, Mapping) else list(episodes)[:TRAJECTORY_PANELS]
    if not shown:
        raise ValueError("episodes is empty: nothing to plot")
    cols = min(2, len(shown))
    rows = -(-len(shown) // cols)
    fig = plt.figure(figsize=(5.2 * cols, 4.6 * rows + 0.8))
    n_uav = shown[0]["q_act"].shape[1]
    for k, arrays in enumerate(shown):
        q_tgt, q_act, q0 = arrays["q_tgt"], arrays["q_act"], arrays["q_start"]
        ue = arrays["ue_pos"][0]
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        ax.scatter(ue[:, 0], ue[:, 1], ue[:, 2], marker="^", color="k", s=22)
        for m in range(n_uav):
            color = f"C{m % 10}"
            realized = np.vstack([q0[0, m], q_act[:, m]])
            ax.plot(realized[:, 0], realized[:, 1], realized[:, 2], "-", color=color, lw=1.6, marker=".", ms=4)
            ax.scatter(q_tgt[:, m, 0], q_tgt[:, m, 1], q_tgt[:, m, 2], marker="x", color=color, s=28, lw=1.2)
            ax.scatter(*q0[0, m], color=color, marker="o", s=36, edgecolors="k", linewidths=0.5)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        if k < len(labels):
            ax.set_title(labels[k], fontsize=9)
    handles = [Line2D([], [], color=f"C{m % 10}", lw=2, label=f"UAV {m}") for m in range(n_uav)]
    handles += [Line2D([], [], color="0.3", lw=1.6, marker=".", label="realized path (one dot per slot)"),
                Line2D([], [], color="0.3", ls="", marker="x", label="commanded target"),
                Line2D([], [], color="0.3", ls="", marker="o", label="start"),
                Line2D([], [], color="k", ls="", marker="^", label="UE")]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.7 / (4.6 * rows + 0.8), 1, 0.96 if title else 1))
    _save(fig, path)
