"""Test trajectories of LERE-FM and LERE-IM (the paper's R_opt) under FM execution (Figs. test-traj1/2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lere.experiments import paper_values
from lere.experiments.convergence import main_jobs
from lere.experiments.core import ExperimentOutput, ReproContext, Table
from lere.marl.job import trajectory_file
from lere.marl.plots import TRAJECTORY_PANELS, plot_trajectories

__all__ = ["run"]


def run(ctx: ReproContext) -> ExperimentOutput:
    jobs = main_jobs(ctx)
    seed = ctx.preset.seeds[0]
    selected = {"LERE-paper-FM": jobs[("LERE-paper", "fm", seed)], "LERE-paper-IM": jobs[("LERE-paper", "im", seed)]}
    ctx.run_jobs(list(selected.values()))
    out = ExperimentOutput(key="trajectories", title="FM-executed test trajectories of LERE-FM and LERE-IM "
                                                      "(Figs. test-traj1/2)")
    rows = []
    ctx.figures_dir.mkdir(parents=True, exist_ok=True)
    window = ctx.base.scenario.se_window
    for name, job in selected.items():
        episodes = []
        for i in range(TRAJECTORY_PANELS):  # a job with fewer test episodes keeps fewer
            path = Path(job.out) / trajectory_file(i)
            if path.is_file():
                with np.load(path) as npz:
                    episodes.append({k: npz[k] for k in npz.files})
        s_eps = [float(d["se_mean"][-min(window, d["se_mean"].shape[0]):].mean()) for d in episodes]
        first = episodes[0]
        err = np.linalg.norm(first["q_act"] - first["q_tgt"], axis=-1)
        rows.append([name, s_eps[0], paper_values.TRAJECTORY_S_EP[name.replace("-paper", "")], float(err.mean())])
        fname = f"traj_{name.replace('-', '_').lower()}.png"
        # plot_trajectories reads the UEs of slot 0 from a per-slot array
        panels = [{**d, "ue_pos": d["ue_pos"][None]} for d in episodes]
        plot_trajectories(panels, ctx.figures_dir / fname, title=f"{name} under FM execution",
                          labels=[f"test episode {i + 1}: S_ep = {s:.2f} bit/s/Hz" for i, s in enumerate(s_eps)])
        seeds = "the first test seed" if len(episodes) == 1 else f"the first {len(episodes)} test seeds"
        out.figures.append((f"Trajectory tests of {name} under FM execution ({seeds})", f"figures/{fname}"))
    out.tables.append(Table(name="trajectories", caption="The first plotted test episode (same test configuration)",
                            columns=["policy", "S_ep", "S_ep paper", "mean ||q_act - q_tgt|| [m]"], rows=rows))
    return out
