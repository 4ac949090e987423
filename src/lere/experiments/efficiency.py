"""Reward-design efficiency of LERE and EUREKA: LLM queries, tokens, executability rate (Section VIII-D)."""

from __future__ import annotations

from lere.experiments import paper_values
from lere.experiments.core import ExperimentOutput, ReproContext, Table
from lere.experiments.evolution_runs import best_metrics, evolution_run

__all__ = ["run"]


def run(ctx: ReproContext) -> ExperimentOutput:
    rows = []
    designer = ctx.base.evolution.designer
    for variant in ("LERE", "EUREKA"):
        result = evolution_run(ctx, variant)
        acc = result.accounting
        paper = paper_values.EFFICIENCY[variant]
        best = best_metrics(result)
        rates = {k: "--" if acc[k] is None else 100.0 * acc[k] for k in ("executability_rate", "rlac_pass_rate")}
        rows.append([variant, acc["llm_queries"], paper["queries"], acc["replies"], acc["total_tokens"], paper["tokens"],
                     rates["executability_rate"], paper["executability"],
                     rates["rlac_pass_rate"] if variant == "LERE" else "--", "--" if best is None else best["S_ep"],
                     float(acc["wall_s"])])
    out = ExperimentOutput(key="efficiency", title="Reward-design efficiency (Section VIII-D)")
    out.tables.append(Table(
        name="efficiency", caption="Queries and tokens of the whole reward-design process; executability rate = "
                                   "candidates that parse and load / candidates generated",
        columns=["method", "LLM queries", "queries paper", "candidates generated", "tokens", "tokens paper",
                 "executability %",
                 "executability % paper", "RLAC pass %", "best S_ep", "wall time [s]"], rows=rows))
    if designer == "offline":
        out.notes.append("These runs used the offline designer (a deterministic rule-based reward editor in this "
                         "project, not an LLM): it sends no queries and uses no tokens, so those cells are 0, and "
                         "its executability is by construction. Point `lere reproduce` at an OpenAI-compatible "
                         "endpoint (`--designer openai --model M [--base-url URL]`) to measure an LLM.")
    else:
        evo = ctx.base.evolution
        out.notes.append(f"Designer: {designer}, model {evo.model!r} at {evo.base_url or 'the SDK default endpoint'}. "
                         "Queries count every request sent (retries included) and tokens the usage the endpoint "
                         "reported; each request and reply is logged in evolution/<variant>/llm/.")
    return out
