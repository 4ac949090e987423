"""Matched tests (IM->IM, FM->FM) and mismatched tests (IM->FM) versus the antenna number N
(Figs. test-1, test-2), with K-means-PPA as the non-learning reference. A policy is trained per N."""

from __future__ import annotations

import numpy as np

from lere.experiments.core import METHOD_REWARDS, ExperimentOutput, ReproContext, Table
from lere.experiments.style import METHOD_COLORS, MOTION_STYLES, figure, save_figure

__all__ = ["run"]


def _kmeans_ppa(ctx: ReproContext, n_antennas: int) -> dict[str, float]:
    from lere.baselines import POLICIES
    from lere.marl import evaluate

    scenario = ctx.config(n_antennas=n_antennas).scenario
    return {motion: float(np.mean(evaluate(POLICIES["kmeans-ppa"](), scenario, motion=motion,
                                           episodes=ctx.preset.eval_episodes, seed=10_000 + ctx.seed).S_ep))
            for motion in ("im", "fm")}


def run(ctx: ReproContext) -> ExperimentOutput:
    from lere.rewards import NAMED_REWARDS

    seed = ctx.preset.seeds[0]
    jobs = {}
    for n in ctx.preset.antennas:
        cfg = ctx.config(n_antennas=n)
        for method, reward in METHOD_REWARDS.items():
            for motion in ("im", "fm"):
                label = f"{method}-{motion.upper()}-N{n}-s{seed}"
                jobs[(method, motion, n)] = ctx.job(label, NAMED_REWARDS[reward], motion, seed, config=cfg)
    results = ctx.run_jobs(list(jobs.values()))
    ppa = {n: _kmeans_ppa(ctx, n) for n in ctx.preset.antennas}

    def mean(method: str, motion: str, n: int, test: str) -> float:
        return float(np.mean(results[jobs[(method, motion, n)].key]["tests"][test]["S_ep"]))

    ns = list(ctx.preset.antennas)
    rows = []
    for n in ns:
        row = [n]
        for method in METHOD_REWARDS:
            row += [mean(method, "im", n, "im"), mean(method, "fm", n, "fm"), mean(method, "im", n, "fm")]
        row += [ppa[n]["im"], ppa[n]["fm"]]
        rows.append(row)
    columns = ["N"]
    for method in METHOD_REWARDS:
        columns += [f"{method} IM->IM", f"{method} FM->FM", f"{method} IM->FM"]
    columns += ["K-means-PPA IM", "K-means-PPA FM"]
    out = ExperimentOutput(key="antennas", title="Matched and mismatched tests versus antenna number "
                                                  "(Figs. test-1, test-2)")
    out.tables.append(Table(name="antennas", caption="Test S_ep [bit/s/Hz] versus N (train -> test motion model)",
                            columns=columns, rows=rows))
    ctx.figures_dir.mkdir(parents=True, exist_ok=True)
    with figure() as (fig, ax):
        for method in METHOD_REWARDS:
            ax.plot(ns, [mean(method, "im", n, "im") for n in ns], "o" + MOTION_STYLES["IM"],
                    color=METHOD_COLORS[method], label=f"{method}-IM (IM test)")
            ax.plot(ns, [mean(method, "fm", n, "fm") for n in ns], "s" + MOTION_STYLES["FM"],
                    color=METHOD_COLORS[method], label=f"{method}-FM (FM test)")
        ax.plot(ns, [ppa[n]["im"] for n in ns], "o--", color=METHOD_COLORS["K-means-PPA"], label="K-means-PPA (IM)")
        ax.plot(ns, [ppa[n]["fm"] for n in ns], "s-", color=METHOD_COLORS["K-means-PPA"], label="K-means-PPA (FM)")
        ax.set(xlabel="antennas per UAV N", ylabel=r"$\bar S^{dl}_{ep}$ [bit/s/Hz]", title="Matched tests")
        ax.set_xticks(ns)
        ax.legend(ncol=2)
        save_figure(fig, ctx.figures_dir / "test_matched.png")
    with figure() as (fig, ax):
        for method in METHOD_REWARDS:
            ax.plot(ns, [mean(method, "im", n, "im") for n in ns], "o--", color=METHOD_COLORS[method],
                    label=f"{method}: IM->IM")
            ax.plot(ns, [mean(method, "im", n, "fm") for n in ns], "v-", color=METHOD_COLORS[method],
                    label=f"{method}: IM->FM")
        ax.set(xlabel="antennas per UAV N", ylabel=r"$\bar S^{dl}_{ep}$ [bit/s/Hz]",
               title="Mismatched tests of IM-trained policies")
        ax.set_xticks(ns)
        ax.legend(ncol=2)
        save_figure(fig, ctx.figures_dir / "test_mismatched.png")
    out.figures = [("Matched-test S_ep versus antenna number (Fig. test-1)", "figures/test_matched.png"),
                   ("Mismatched-test S_ep versus antenna number (Fig. test-2)", "figures/test_mismatched.png")]
    out.notes.append(f"One training seed per N (seed {seed}); {ctx.preset.eval_episodes} test episodes each.")
    return out
