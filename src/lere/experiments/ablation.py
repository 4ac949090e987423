"""Reward-structure and feedback ablation (Table ablation) and the reward-evolution ablation with and
without context (Table planner_context_ablation); FM training, FM tests."""

from __future__ import annotations

import numpy as np

from lere.experiments import paper_values
from lere.experiments.convergence import main_jobs
from lere.experiments.core import ExperimentOutput, ReproContext, Table, s_ep_sample
from lere.experiments.evolution_runs import best_metrics, best_sample, evolution_run, round_best_metrics

__all__ = ["run"]


def _test(results: list[dict]) -> dict[str, float]:
    """FM-test S_ep / PER_ep over every test episode of every training seed."""
    return {metric: float(np.mean([r["tests"]["fm"][metric] for r in results])) for metric in ("S_ep", "PER_ep")}


def run(ctx: ReproContext) -> ExperimentOutput:
    from lere.rewards import NAMED_REWARDS

    # The reward-structure rows train on every seed of the preset, like Table cross_eval; Full LERE is the main
    # LERE-FM job of each seed (the same key, so it trains once).
    main = main_jobs(ctx)
    structure = {"Full LERE": [main[("LERE", "fm", s)] for s in ctx.preset.seeds],
                 "Only Global": [ctx.job(f"OnlyGlobal-FM-N6-s{s}", NAMED_REWARDS["only_global"], "fm", s)
                                 for s in ctx.preset.seeds],
                 "Only Local": [ctx.job(f"OnlyLocal-FM-N6-s{s}", NAMED_REWARDS["only_local"], "fm", s)
                                for s in ctx.preset.seeds]}
    results = ctx.run_jobs([job for jobs in structure.values() for job in jobs])
    measured = {name: _test([results[job.key] for job in jobs]) for name, jobs in structure.items()}
    samples = {f"{name}:fm": s_ep_sample(jobs, results, "fm") for name, jobs in structure.items()}
    for variant in ("w/o Macro", "w/o Micro", "w/o Logic"):
        evolved = evolution_run(ctx, variant)
        measured[variant] = best_metrics(evolved)
        sample = best_sample(evolved)
        if sample is not None:
            samples[f"{variant}:fm"] = sample
    none = {"S_ep": "--", "PER_ep": "--"}  # no candidate of the run trained
    rows = [[name, (measured[name] or none)["S_ep"], paper_values.ABLATION[name]["S_ep"],
             (measured[name] or none)["PER_ep"], paper_values.ABLATION[name]["PER_ep"]]
            for name in paper_values.ABLATION]
    out = ExperimentOutput(key="ablation", title="Reward-structure, feedback and context ablations "
                                                  "(Tables ablation, planner_context_ablation)", samples=samples)
    out.tables.append(Table(
        name="ablation", caption="FM-trained, FM-tested S_ep [bit/s/Hz] and PER_ep. Full/Only Global/Only Local "
                                 "train the paper's R_opt and its parts on every training seed of the preset "
                                 "(means over seeds and test episodes); w/o rows run our evolution loop without "
                                 "that feedback and report its best reward's test metrics.",
        columns=["variant", "S_ep", "S_ep paper", "PER_ep", "PER_ep paper"], rows=rows))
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
    out.tables.append(Table(name="evolution_ablation", caption="Best candidate per round, with and without the "
                                                               "history context", columns=columns, rows=evo_rows))
    out.notes.append("A '--' cell in the evolution ablation is a round in which no candidate passed screening "
                     "(nothing was trained) or a round the preset does not run.")
    return out
