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


def plot_trajectories(arrays: Mapping[str, np.ndarray], path: str | os.PathLike[str], title: str = "") -> None:
    """Commanded targets (dashed, x markers) and realized positions (solid) per UAV over one episode,
    with the UEs on the ground; ``arrays`` is an ``EpisodeRecord.arrays`` mapping."""
    plt = _figure()
    q_tgt, q_act, q0 = arrays["q_tgt"], arrays["q_act"], arrays["q_start"]
    ue = arrays["ue_pos"][0]
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.scatter(ue[:, 0], ue[:, 1], ue[:, 2], marker="^", color="k", s=25, label="UE")
    for m in range(q_act.shape[1]):
        color = f"C{m % 10}"
        realized = np.vstack([q0[0, m], q_act[:, m]])
        ax.plot(realized[:, 0], realized[:, 1], realized[:, 2], "-", color=color, lw=1.5,
                label=f"UAV {m} realized")
        ax.plot(q_tgt[:, m, 0], q_tgt[:, m, 1], q_tgt[:, m, 2], "x--", color=color, lw=0.8, ms=3,
                alpha=0.7, label=f"UAV {m} target")
        ax.scatter(*q0[0, m], color=color, marker="o", s=30)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(fontsize=7, loc="upper left", ncol=2)
    if title:
        ax.set_title(title)
    _save(fig, path)
