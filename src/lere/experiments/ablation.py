"""Reward-structure and feedback ablation (Table ablation) and the reward-evolution ablation with and
without context (Table planner_context_ablation); FM training, FM tests.

Every row of Table ablation is a policy trained at the main budget on every training seed, so any two rows
compare at equal budgets: the structure rows train the paper's R_opt and its global or local terms alone; the
feedback rows run our LERE loop and each of its w/o variants at one evolution budget, then retrain each run's
best reward (Full LERE: the full loop's, the LERE-ours policies of Table cross_eval).
"""

from __future__ import annotations

import numpy as np

from lere.experiments import paper_values
from lere.experiments.convergence import main_jobs
from lere.experiments.core import ExperimentOutput, ReproContext, Table, s_ep_sample
from lere.experiments.evolution_runs import evolution_run, evolved_rewards, retrained_jobs, round_best_metrics

__all__ = ["run", "FEEDBACK_VARIANTS"]

FEEDBACK_VARIANTS = ("w/o Macro", "w/o Micro", "w/o Logic")


def _test(results: list[dict]) -> dict[str, float]:
    """FM-test S_ep / PER_ep over every test episode of every training seed."""
    return {metric: float(np.mean([r["tests"]["fm"][metric] for r in results])) for metric in ("S_ep", "PER_ep")}


def run(ctx: ReproContext) -> ExperimentOutput:
    from lere.rewards import NAMED_REWARDS

    seeds = ctx.preset.seeds
    main = main_jobs(ctx)
    families = {"LERE-paper": [main[("LERE-paper", "fm", s)] for s in seeds],
                "Only Global": [ctx.job(f"OnlyGlobal-FM-N6-s{s}", NAMED_REWARDS["only_global"], "fm", s)
                                for s in seeds],
                "Only Local": [ctx.job(f"OnlyLocal-FM-N6-s{s}", NAMED_REWARDS["only_local"], "fm", s) for s in seeds]}
    evolved = evolved_rewards(ctx, ("LERE",) + FEEDBACK_VARIANTS)
    retrained = retrained_jobs(ctx, evolved, ("fm",))
    for family in evolved:
        families[family] = [retrained[(family, "fm", s)] for s in seeds]
    results = ctx.run_jobs([job for jobs in families.values() for job in jobs])
    measured = {name: _test([results[job.key] for job in jobs]) for name, jobs in families.items()}
    samples = {f"{name}-FM:fm": s_ep_sample(jobs, results, "fm") for name, jobs in families.items()}
    at_evolution_budget = {variant: evolution_run(ctx, variant).best_metrics for variant in ("LERE",) + FEEDBACK_VARIANTS}
    rows = []
    for name, family, reward in (("Full LERE", "LERE-paper", "the paper's R_opt"),
                                 ("Only Global", "Only Global", "R_opt's global terms"),
                                 ("Only Local", "Only Local", "R_opt's local terms"),
                                 ("Full LERE", "LERE-ours", "our full loop's R_opt"),
                                 *((v, v, f"the best reward of our loop {v}") for v in FEEDBACK_VARIANTS)):
        got = measured.get(family)
        variant = "LERE" if family == "LERE-ours" else family
        evo = at_evolution_budget.get(variant) or {}
        rows.append([name, reward, "--" if got is None else got["S_ep"], paper_values.ABLATION[name]["S_ep"],
                     "--" if got is None else got["PER_ep"], paper_values.ABLATION[name]["PER_ep"],
                     evo.get("S_ep", "--") if variant in at_evolution_budget else "--"])
    out = ExperimentOutput(key="ablation", title="Reward-structure, feedback and context ablations "
                                                  "(Tables ablation, planner_context_ablation)", samples=samples)
    out.tables.append(Table(
        name="ablation", caption="FM-trained, FM-tested S_ep [bit/s/Hz] and PER_ep, every row trained at the main "
                                 "budget on every training seed (means over seeds and test episodes); the last "
                                 "column is what the loop itself measured of that reward at the evolution budget "
                                 "(its own test seeds)",
        columns=["variant", "reward", "S_ep", "S_ep paper", "PER_ep", "PER_ep paper", "S_ep at the evolution budget"],
        rows=rows))
    evo_rows = []
    for variant in ("LERE", "w/o Context"):
        per_round = round_best_metrics(evolution_run(ctx, variant))
        paper = paper_values.EVOLUTION_ABLATION[variant]
        for metric in ("S_ep", "PER_ep"):
            ours = [None if r is None else r[metric] for r in per_round]
            row: list = [variant, metric]
            for i in range(max(len(ours), len(paper[metric]))):
                row.append(ours[i] if i < len(ours) and ours[i] is not None else "--")
                row.append(paper[metric][i] if i < len(paper[metric]) else "--")
            evo_rows.append(row)
    n_rounds = max(len(r) for r in evo_rows) // 2 - 1
    columns = ["variant", "metric"]
    for i in range(n_rounds):
        name = "Initial" if i == 0 else f"Iter {i}"
        columns += [name, f"{name} paper"]
    out.tables.append(Table(name="evolution_ablation", caption="Best candidate per round at the evolution budget, "
                                                               "with and without the history context",
                            columns=columns, rows=evo_rows))
    missing = [v for v in ("LERE",) + FEEDBACK_VARIANTS if ("LERE-ours" if v == "LERE" else v) not in evolved]
    out.notes.append("A '--' cell in the evolution ablation is a round in which no candidate passed screening "
                     "(nothing was trained) or a round the preset does not run." +
                     (f" {', '.join(missing)}: the loop trained no candidate, so there is no reward to retrain."
                      if missing else ""))
    return out
