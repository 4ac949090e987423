"""Training convergence of S_ep under IM and FM, and of PER_ep under FM (Figs. train-se, train-per)."""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import MaxNLocator

from lere.experiments.core import METHOD_REWARDS, ExperimentOutput, ReproContext, Table
from lere.experiments.style import METHOD_COLORS, MOTION_STYLES, figure, save_figure
from lere.jobs import TrainJob

__all__ = ["main_jobs", "run"]


def main_jobs(ctx: ReproContext) -> dict[tuple[str, str, int], TrainJob]:
    """(method, motion, seed) -> the N=6 training job that Figs. train-se/per and Table cross_eval share."""
    from lere.rewards import NAMED_REWARDS

    jobs = {}
    for method, reward in METHOD_REWARDS.items():
        for motion in ("im", "fm"):
            for seed in ctx.preset.seeds:
                jobs[(method, motion, seed)] = ctx.job(f"{method}-{motion.upper()}-N6-s{seed}",
                                                       NAMED_REWARDS[reward], motion, seed)
    return jobs


def _curves(results: list[dict], metric: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Episode index, mean and standard deviation over seeds of a per-episode training metric."""
    length = min(len(r["history"]) for r in results)
    values = np.array([[row[metric] for row in r["history"][:length]] for r in results], dtype=np.float64)
    episodes = np.arange(1, length + 1)
    return episodes, values.mean(axis=0), values.std(axis=0)


def _smooth(y: np.ndarray, width: int) -> np.ndarray:
    if width <= 1 or y.size < width:
        return y
    kernel = np.ones(width) / width
    padded = np.concatenate([np.full(width - 1, y[0]), y])
    return np.convolve(padded, kernel, mode="valid")


def run(ctx: ReproContext) -> ExperimentOutput:
    jobs = main_jobs(ctx)
    results = ctx.run_jobs(list(jobs.values()))
    out = ExperimentOutput(key="convergence", title="Training convergence under IM and FM (Figs. train-se, train-per)")
    width = max(1, ctx.preset.episodes // 20)
    rows = []
    with figure() as (fig_se, ax_se), figure() as (fig_per, ax_per):
        for method in METHOD_REWARDS:
            for motion in ("im", "fm"):
                runs = [results[jobs[(method, motion, s)].key] for s in ctx.preset.seeds]
                ep, mean, std = _curves(runs, "S_ep")
                m, s = _smooth(mean, width), _smooth(std, width)
                label = f"{method}-{motion.upper()}"
                ax_se.plot(ep, m, MOTION_STYLES[motion.upper()], color=METHOD_COLORS[method], label=label)
                ax_se.fill_between(ep, m - s, m + s, color=METHOD_COLORS[method], alpha=0.12)
                tail = max(1, len(mean) // 10)
                _, per_mean, _ = _curves(runs, "PER_ep")
                rows.append([label, float(mean[-tail:].mean()), float(per_mean[-tail:].mean()), len(runs)])
                if motion == "fm":
                    _, pm, ps = _curves(runs, "PER_ep")
                    pm, ps = _smooth(pm, width), _smooth(ps, width)
                    ax_per.plot(ep, pm, color=METHOD_COLORS[method], label=label)
                    ax_per.fill_between(ep, np.maximum(pm - ps, 0), pm + ps, color=METHOD_COLORS[method], alpha=0.12)
        # the warm-up (uniform or prior actions, no updates yet) is where no curve can be learning
        config = next(iter(jobs.values())).config
        warm_end = config.maddpg.warmup_steps / config.scenario.episode_length
        for ax in (ax_se, ax_per):
            if warm_end > 0:
                ax.axvspan(0.5, min(warm_end, len(ep)) + 0.5, color="0.85", alpha=0.6, lw=0,
                           label=f"warm-up, no updates ({config.maddpg.warmup_steps} steps)")
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # episodes are whole
        ax_se.set(xlabel="training episode", ylabel=r"$\bar S^{dl}_{ep}$ [bit/s/Hz]",
                  title=f"S_ep during training (mean ± std over {len(ctx.preset.seeds)} seeds)")
        ax_se.legend(ncol=2)
        ax_per.set(xlabel="training episode", ylabel=r"PER$_{ep}$", title="PER_ep during FM training")
        ax_per.legend()
        ctx.figures_dir.mkdir(parents=True, exist_ok=True)
        save_figure(fig_se, ctx.figures_dir / "train_se.png")
        save_figure(fig_per, ctx.figures_dir / "train_per.png")
    out.figures = [("Convergence of S_ep under IM and FM training (Fig. train-se)", "figures/train_se.png"),
                   ("Convergence of PER_ep under FM training (Fig. train-per)", "figures/train_per.png")]
    out.tables.append(Table(
        name="convergence_final", caption="Training metrics averaged over the last 10 % of episodes",
        columns=["run", "S_ep (train)", "PER_ep (train)", "seeds"], rows=rows))
    out.notes.append("Training-time S_ep/PER_ep are measured on exploration episodes (noisy actions, "
                     "training UE layouts); the test tables use fixed test seeds without noise.")
    return out
