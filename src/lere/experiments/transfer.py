"""Reward transferability: R_opt retrained under other (M, K) at N=6 (Fig. reward_transfer)."""

from __future__ import annotations

import numpy as np

from lere.experiments.core import ExperimentOutput, ReproContext, Table
from lere.experiments.style import figure, save_figure

__all__ = ["run"]


def run(ctx: ReproContext) -> ExperimentOutput:
    from lere.rewards import NAMED_REWARDS

    seed = ctx.preset.seeds[0]
    # (M, K) = (4, 10) at N = 6 is the main LERE-FM job: the key is the same, so it runs once.
    jobs = {(m, k): ctx.job(f"LERE-FM-M{m}K{k}-s{seed}", NAMED_REWARDS["lere_opt"], "fm", seed,
                            config=ctx.config(n_antennas=6, n_uavs=m, n_ues=k))
            for m, k in ctx.preset.scales}
    results = ctx.run_jobs(list(jobs.values()))
    out = ExperimentOutput(key="transfer", title="Reward transferability across task scales (Fig. reward_transfer)")
    rows = []
    ctx.figures_dir.mkdir(parents=True, exist_ok=True)
    with figure() as (fig, ax):
        for (m, k), job in jobs.items():
            history = results[job.key]["history"]
            ret = np.array([row["return"] for row in history])
            episodes = np.arange(1, ret.size + 1)
            ax.plot(episodes, ret, label=f"M={m}, K={k}")
            tail = max(1, ret.size // 10)
            rows.append([f"M={m}, K={k}", float(ret[:tail].mean()), float(ret[-tail:].mean()),
                         float(np.mean(results[job.key]["tests"]["fm"]["S_ep"]))])
        ax.set(xlabel="training episode", ylabel="mean episodic return", title="R_opt under different (M, K), N = 6")
        ax.legend()
        save_figure(fig, ctx.figures_dir / "reward_transfer.png")
    out.figures.append(("LERE reward convergence under different task scales (Fig. reward_transfer)",
                        "figures/reward_transfer.png"))
    out.tables.append(Table(name="transfer", caption="Mean episodic return early/late in training and FM-test S_ep",
                            columns=["scale", "return (first 10 %)", "return (last 10 %)", "test S_ep (FM)"],
                            rows=rows))
    out.notes.append("As in the paper, returns are not comparable across scales (reward magnitudes grow with M and "
                     "K); the trend within each curve is what matters.")
    return out
