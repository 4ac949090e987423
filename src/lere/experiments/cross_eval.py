"""Table cross_eval: matched and mismatched tests at N=6 with Delta_drop and Delta_gain.

Five reward families, each IM- and FM-trained on every training seed at the main budget: the paper's three as
published (Human, EUREKA-paper, LERE-paper = R_opt) and the best rewards our LERE and EUREKA loops evolved
(LERE-ours, EUREKA-ours), retrained at the same budget. Delta_drop and Delta_gain carry 95 % delta-method
intervals over training x test seeds (:mod:`lere.experiments.metrics`). When the IM -> FM study
(:mod:`lere.experiments.imfm`) is in the same output folder, its conclusion is stated here.
"""

from __future__ import annotations

import numpy as np

from lere.experiments import paper_values
from lere.experiments.claims import POLICY_NOTE
from lere.experiments.convergence import main_jobs
from lere.experiments.core import ExperimentOutput, ReproContext, Table, baseline_budget, s_ep_sample
from lere.experiments.evolution_runs import evolved_rewards, retrained_jobs
from lere.experiments.metrics import delta_drop_interval, delta_gain_interval

__all__ = ["run", "cross_eval_rows", "PAPER_ROW", "cross_eval_jobs"]

# our family -> the paper's row it is read against
PAPER_ROW = {"Human": "Human", "EUREKA-paper": "EUREKA", "LERE-paper": "LERE", "EUREKA-ours": "EUREKA",
             "LERE-ours": "LERE"}


def _pooled(results: list[dict], motion: str, metric: str) -> float:
    """Mean over all test episodes of all training seeds."""
    return float(np.mean([x for r in results for x in r["tests"][motion][metric]]))


def _cells(results: list[dict], motion: str) -> list[np.ndarray]:
    return [np.array([r["tests"][motion]["S_ep"] for r in results])]


def _pct(value: float, ci) -> str:
    return f"{value:+.1f} %" + ("" if ci is None else f" [{ci[0]:+.1f}, {ci[1]:+.1f}]")


def cross_eval_rows(per_family: dict[str, dict[str, list[dict]]]) -> list[list]:
    """Rows of the table from ``family -> motion -> results over seeds`` (the paper's definitions)."""
    rows = []
    for family, by_motion in per_family.items():
        im, fm = by_motion["im"], by_motion["fm"]
        p_im, p_fm = (paper_values.CROSS_EVAL[f"{PAPER_ROW[family]}-{m}"] for m in ("IM", "FM"))
        drop = _pct(*delta_drop_interval(_cells(im, "im"), _cells(im, "fm")))
        gain = _pct(*delta_gain_interval(_cells(fm, "fm"), _cells(im, "fm")))
        rows.append([f"{family}-IM", _pooled(im, "im", "S_ep"), p_im["S_IM"], _pooled(im, "fm", "S_ep"),
                     p_im["S_FM"], _pooled(im, "fm", "PER_ep"), p_im["PER"], drop, p_im["drop"], "--", "--"])
        rows.append([f"{family}-FM", "--", "--", _pooled(fm, "fm", "S_ep"), p_fm["S_FM"], _pooled(fm, "fm", "PER_ep"),
                     p_fm["PER"], "--", "--", gain, p_fm["gain"]])
    return rows


def _kmeans_ppa(like) -> tuple[dict, list]:
    """K-means-PPA on the FM tests of the training job ``like``: its sample and its table row."""
    from lere.baselines import POLICIES
    from lere.marl import evaluate

    ev = evaluate(POLICIES["kmeans-ppa"](), like.config.scenario, motion="fm", episodes=like.eval_episodes,
                  seed=like.eval_seed)
    row = ["K-means-PPA", "--", "--", ev.S_ep_mean, "--", ev.PER_ep_mean, "--", "--", "--", "--", "--"]
    return {"test_seeds": [int(s) for s in ev.seeds], "S_ep": [[float(x) for x in ev.S_ep]],
            "budget": baseline_budget(like.config.scenario), "curves": None}, row


def cross_eval_jobs(ctx: ReproContext) -> dict:
    """(family, motion, seed) -> job: the paper's rewards' main jobs and, on a fixed user layout (the paper's
    reading, where our loops evolve), our loops' best rewards retrained. The beyond-the-paper reading with a new
    layout every episode compares the paper's rewards with K-means-PPA only."""
    jobs = dict(main_jobs(ctx))
    if ctx.base.scenario.ue_layout == "fixed":
        jobs.update(retrained_jobs(ctx, evolved_rewards(ctx, ("LERE", "EUREKA")), ("im", "fm")))
    return jobs


def run(ctx: ReproContext) -> ExperimentOutput:
    jobs = cross_eval_jobs(ctx)
    results = ctx.run_jobs(list(jobs.values()))
    families = list(dict.fromkeys(family for family, _, _ in jobs))
    per_family = {f: {motion: [results[jobs[(f, motion, s)].key] for s in ctx.preset.seeds]
                      for motion in ("im", "fm")} for f in families}
    out = ExperimentOutput(key="cross_eval", title="Matched and mismatched tests at N=6 (Table cross_eval)")
    kmeans_sample, kmeans_row = _kmeans_ppa(jobs[("LERE-paper", "fm", ctx.preset.seeds[0])])
    out.tables.append(Table(
        name="cross_eval",
        caption="S_ep,IM / S_ep,FM [bit/s/Hz], PER_ep under FM tests, Delta_drop = (S_IM - S_FM)/S_IM of the "
                "IM-trained policy, Delta_gain = (S_FM(FM-trained) - S_FM(IM-trained))/S_FM(IM-trained) [%, 95 % "
                "interval over training x test seeds]; " + POLICY_NOTE,
        columns=["policy", "S_IM", "S_IM paper", "S_FM", "S_FM paper", "PER_ep", "PER_ep paper",
                 "Delta_drop %", "Delta_drop % paper", "Delta_gain %", "Delta_gain % paper"],
        rows=[[("--" if v is None else v) for v in row] for row in cross_eval_rows(per_family)] + [kmeans_row]))
    # per-layout S_ep for the claims table: every trained policy under both tests, and K-means-PPA on the
    # same test seeds (the paper's non-MARL reference, Fig. test-1)
    for family in families:
        for motion, tests in (("im", ("im", "fm")), ("fm", ("fm",))):
            trained = [jobs[(family, motion, s)] for s in ctx.preset.seeds]
            for test in tests:
                out.samples[f"{family}-{motion.upper()}:{test}"] = s_ep_sample(trained, results, test)
    out.samples["K-means-PPA:fm"] = kmeans_sample
    fixed = ctx.base.scenario.ue_layout == "fixed"
    missing = [f for f in ("LERE-ours", "EUREKA-ours") if f not in families] if fixed else []
    designer = ctx.base.evolution.designer
    out.notes.append(f"Our values pool {ctx.preset.eval_episodes} test episodes (fixed test seeds) of each of "
                     f"{len(ctx.preset.seeds)} training seeds; K-means-PPA (not trained, the paper's non-MARL "
                     "reference of Fig. test-1) on the same FM tests. " +
                     ((f"The -ours rewards come from our loops with the {designer} designer" +
                       (" (a rule-based editor, not an LLM)" if designer == "offline" else "") + ".") if fixed else
                      "With a new layout every episode only the paper's rewards are trained (our loops evolve on the "
                      "fixed layouts).") +
                     (f" {', '.join(missing)}: the loop trained no candidate, so there is no reward to retrain."
                      if missing else ""))
    return out
