"""Table cross_eval: matched and mismatched tests at N=6 with Delta_drop and Delta_gain."""

from __future__ import annotations

import numpy as np

from lere.experiments import paper_values
from lere.experiments.convergence import main_jobs
from lere.experiments.core import METHOD_REWARDS, ExperimentOutput, ReproContext, Table, s_ep_sample
from lere.experiments.metrics import delta_drop, delta_gain

__all__ = ["run", "cross_eval_rows"]


def _pooled(results: list[dict], motion: str, metric: str) -> float:
    """Mean over all test episodes of all training seeds."""
    return float(np.mean([x for r in results for x in r["tests"][motion][metric]]))


def cross_eval_rows(per_method: dict[str, dict[str, list[dict]]]) -> list[list]:
    """Rows of the table from ``method -> motion -> results over seeds`` (the paper's definitions)."""
    rows = []
    for method, by_motion in per_method.items():
        im, fm = by_motion["im"], by_motion["fm"]
        s_im_im = _pooled(im, "im", "S_ep")
        s_im_fm = _pooled(im, "fm", "S_ep")
        s_fm_fm = _pooled(fm, "fm", "S_ep")
        p_im, p_fm = paper_values.CROSS_EVAL[f"{method}-IM"], paper_values.CROSS_EVAL[f"{method}-FM"]
        rows.append([f"{method}-IM", s_im_im, p_im["S_IM"], s_im_fm, p_im["S_FM"], _pooled(im, "fm", "PER_ep"),
                     p_im["PER"], delta_drop(s_im_im, s_im_fm), p_im["drop"], "--", "--"])
        rows.append([f"{method}-FM", "--", "--", s_fm_fm, p_fm["S_FM"], _pooled(fm, "fm", "PER_ep"), p_fm["PER"],
                     "--", "--", delta_gain(s_fm_fm, s_im_fm), p_fm["gain"]])
    return rows


def _kmeans_ppa(like) -> tuple[dict, list]:
    """K-means-PPA on the FM tests of the training job ``like``: its sample and its table row."""
    from lere.baselines import POLICIES
    from lere.marl import evaluate

    ev = evaluate(POLICIES["kmeans-ppa"](), like.config.scenario, motion="fm", episodes=like.eval_episodes,
                  seed=like.eval_seed)
    row = ["K-means-PPA", "--", "--", ev.S_ep_mean, "--", ev.PER_ep_mean, "--", "--", "--", "--", "--"]
    return {"test_seeds": [int(s) for s in ev.seeds], "S_ep": [[float(x) for x in ev.S_ep]]}, row


def run(ctx: ReproContext) -> ExperimentOutput:
    jobs = main_jobs(ctx)
    results = ctx.run_jobs(list(jobs.values()))
    per_method = {method: {motion: [results[jobs[(method, motion, s)].key] for s in ctx.preset.seeds]
                           for motion in ("im", "fm")} for method in METHOD_REWARDS}
    out = ExperimentOutput(key="cross_eval", title="Matched and mismatched tests at N=6 (Table cross_eval)")
    kmeans_sample, kmeans_row = _kmeans_ppa(jobs[("LERE", "fm", ctx.preset.seeds[0])])
    out.tables.append(Table(
        name="cross_eval",
        caption="S_ep,IM / S_ep,FM [bit/s/Hz], PER_ep under FM tests, Delta_drop = (S_IM - S_FM)/S_IM of the "
                "IM-trained policy, Delta_gain = (S_FM(FM-trained) - S_FM(IM-trained))/S_FM(IM-trained) [%]",
        columns=["policy", "S_IM", "S_IM paper", "S_FM", "S_FM paper", "PER_ep", "PER_ep paper",
                 "Delta_drop %", "Delta_drop % paper", "Delta_gain %", "Delta_gain % paper"],
        rows=[[("--" if v is None else v) for v in row] for row in cross_eval_rows(per_method)] + [kmeans_row]))
    # per-layout S_ep for the claims table: every trained policy under both tests, and K-means-PPA on the
    # same test seeds (the paper's non-MARL reference, Fig. test-1)
    for method in METHOD_REWARDS:
        for motion, tests in (("im", ("im", "fm")), ("fm", ("fm",))):
            trained = [jobs[(method, motion, s)] for s in ctx.preset.seeds]
            for test in tests:
                out.samples[f"{method}-{motion.upper()}:{test}"] = s_ep_sample(trained, results, test)
    out.samples["K-means-PPA:fm"] = kmeans_sample
    out.notes.append(f"Our values pool {ctx.preset.eval_episodes} test episodes (fixed test seeds) of each of "
                     f"{len(ctx.preset.seeds)} training seeds; K-means-PPA (not trained, the paper's non-MARL "
                     "reference of Fig. test-1) on the same FM tests.")
    return out
