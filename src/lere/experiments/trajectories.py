"""Test trajectories of LERE-FM and LERE-IM (the paper's R_opt) under FM execution (Figs. test-traj1/2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lere.experiments import paper_values
from lere.experiments.convergence import main_jobs
from lere.experiments.core import ExperimentOutput, ReproContext, Table
from lere.experiments.style import figure, save_figure

__all__ = ["run", "plot_trajectory"]


def plot_trajectory(path, data: dict[str, np.ndarray], title: str) -> None:
    """3D plot of each UAV's target (dashed, x markers) and realized (solid) positions over an episode."""
    q_tgt, q_act, q_start, ue = data["q_tgt"], data["q_act"], data["q_start"], data["ue_pos"]
    colors = ["#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3", "#8c8c8c"]
    with figure(width=6.4, height=5.2, subplot_kw={"projection": "3d"}) as (fig, ax):
        ax.scatter(ue[:, 0], ue[:, 1], ue[:, 2], marker="^", color="k", s=18, label="UEs")
        for m in range(q_act.shape[1]):
            c = colors[m % len(colors)]
            real = np.vstack([q_start[0, m], q_act[:, m]])
            ax.plot(real[:, 0], real[:, 1], real[:, 2], "-", color=c, label=f"UAV {m} realized")
            ax.plot(q_tgt[:, m, 0], q_tgt[:, m, 1], q_tgt[:, m, 2], "x--", color=c, ms=3, lw=0.8,
                    label=f"UAV {m} target")
            ax.scatter(*q_start[0, m], color=c, marker="o", s=25)
        ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="altitude [m]", title=title)
        ax.legend(fontsize=6, ncol=2, loc="upper left")
        save_figure(fig, path)


def run(ctx: ReproContext) -> ExperimentOutput:
    jobs = main_jobs(ctx)
    seed = ctx.preset.seeds[0]
    selected = {"LERE-paper-FM": jobs[("LERE-paper", "fm", seed)], "LERE-paper-IM": jobs[("LERE-paper", "im", seed)]}
    ctx.run_jobs(list(selected.values()))
    out = ExperimentOutput(key="trajectories", title="FM-executed test trajectories of LERE-FM and LERE-IM "
                                                      "(Figs. test-traj1/2)")
    rows = []
    ctx.figures_dir.mkdir(parents=True, exist_ok=True)
    for name, job in selected.items():
        with np.load(Path(job.out) / "trajectory_fm.npz") as npz:
            data = {k: npz[k] for k in npz.files}
        window = min(ctx.base.scenario.se_window, data["se_mean"].shape[0])
        s_ep = float(data["se_mean"][-window:].mean())
        err = np.linalg.norm(data["q_act"] - data["q_tgt"], axis=-1)
        rows.append([name, s_ep, paper_values.TRAJECTORY_S_EP[name.replace("-paper", "")], float(err.mean())])
        fname = f"traj_{name.replace('-', '_').lower()}.png"
        plot_trajectory(ctx.figures_dir / fname, data, f"{name} under FM execution, S_ep = {s_ep:.2f} bit/s/Hz")
        out.figures.append((f"Trajectory test of {name} under FM execution (first test seed)", f"figures/{fname}"))
    out.tables.append(Table(name="trajectories", caption="The plotted test episode (same test configuration)",
                            columns=["policy", "S_ep", "S_ep paper", "mean ||q_act - q_tgt|| [m]"], rows=rows))
    return out
