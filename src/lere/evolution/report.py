"""The human-readable face of an evolution run: ``report.md``, ``candidates.csv`` and ``evolution.png``."""

from __future__ import annotations

from pathlib import Path

from lere.evolution.records import TIE_S_EP, EvolutionResult

__all__ = ["render_report", "candidates_csv", "plot_rounds", "best_ties", "tied_text"]

_CSV_COLUMNS = ("round", "name", "executable", "screen_stage", "rlac_passed", "rlac_margin", "train_status",
                "S_ep", "PER_ep", "train_wall_s", "prompt_tokens", "completion_tokens")


def candidates_csv(result: EvolutionResult) -> str:
    """One row per candidate: screening, training and metrics."""
    import csv
    import io

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(_CSV_COLUMNS)
    for r in result.rounds:
        for c in r["candidates"]:
            writer.writerow([r["round"], *("" if c[k] is None else c[k] for k in _CSV_COLUMNS[1:])])
    return buf.getvalue()


def plot_rounds(result: EvolutionResult, path: Path) -> None:
    """Evaluation S_ep and PER_ep of every trained candidate per round, R_i* joined by a line."""
    import io

    import matplotlib.pyplot as plt  # the user's backend: the ``lere`` command picks Agg for itself

    from lere.io import atomic_write_bytes

    fig, (ax_s, ax_p) = plt.subplots(1, 2, figsize=(9, 3.5))
    for r in result.rounds:
        pts = [c for c in r["candidates"] if c["S_ep"] is not None]
        ax_s.scatter([r["round"]] * len(pts), [c["S_ep"] for c in pts], color="0.6", s=14)
        ax_p.scatter([r["round"]] * len(pts), [c["PER_ep"] for c in pts], color="0.6", s=14)
    best = [b for b in result.per_round_best if b is not None]
    ax_s.plot([b["round"] for b in best], [b["S_ep"] for b in best], "o-", color="C0", label="R_i*")
    ax_p.plot([b["round"] for b in best], [b["PER_ep"] for b in best], "o-", color="C1", label="R_i*")
    ax_s.set(xlabel="round (0 = initial)", ylabel="test S_ep [bit/s/Hz]", title=f"{result.method.upper()}: SE")
    ax_p.set(xlabel="round (0 = initial)", ylabel="test PER_ep [-]", title=f"{result.method.upper()}: PER")
    for ax in (ax_s, ax_p):
        ax.xaxis.get_major_locator().set_params(integer=True)
        # an offset axis ("+3.1e0") draws a 1e-4 difference as a tall step
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.grid(alpha=0.3)
        ax.legend(loc="best")
    note = _flat_note(result)
    if note:  # flat lines are no plotting fault: say what they mean
        fig.text(0.5, 0.01, note, ha="center", va="bottom", fontsize=8, wrap=True)
    fig.tight_layout(rect=(0, 0.08 if note else 0, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


UNLEARNED_UPDATES = 1
"""a training that made at most this many gradient updates learned nothing: its policy is its initial one"""


def _flat_note(result: EvolutionResult) -> str:
    """Why the curves of ``evolution.png`` are flat, when they are: no training learned anything (at most
    UNLEARNED_UPDATES gradient updates each), or every candidate's S_ep lies within the tie margin."""
    updates = [u for b in result.per_round_best if b is not None for u in (b.get("updates") or {}).values()
               if u is not None]
    if updates and max(updates) <= UNLEARNED_UPDATES:
        return (f"Flat: no candidate learned at this budget (each training made at most {max(updates)} gradient "
                "update(s)), so every policy is its initial one and the rewards cannot differ in S_ep or PER_ep.")
    s_ep = [c["S_ep"] for r in result.rounds for c in r["candidates"] if c["S_ep"] is not None]
    if len(s_ep) > 1 and max(s_ep) - min(s_ep) < TIE_S_EP:
        return (f"Flat: every candidate's test S_ep lies within {TIE_S_EP:g} bit/s/Hz of the others, which the test "
                "episodes cannot tell apart at this budget.")
    return ""


def best_ties(result: EvolutionResult) -> tuple[list[str], dict[str, int | None]]:
    """The candidates of R_opt's round that its evaluation S_ep cannot be told from, and the gradient updates each
    tied training made (R_opt's included)."""
    m = result.best_metrics
    best = next((b for b in result.per_round_best
                 if b is not None and b["round"] == m.get("round") and b["name"] == result.best_name), None)
    return ([], {}) if best is None else (best["tied_with"], best.get("updates", {}))


def tied_text(names: list[str], updates: dict[str, int | None] | None = None) -> str:
    """Says why R_i* was picked among candidates the evaluation cannot tell apart: nothing was learned (their
    trainings made no updates to speak of), or the test episodes cannot separate them."""
    counts = [u for u in (updates or {}).values() if u is not None]
    if counts and max(counts) <= UNLEARNED_UPDATES:
        return (f"tied with {', '.join(names)}: their trainings made {max(counts)} gradient update(s) at most, so "
                "nothing was learned at this budget and every policy is its initial one; R_opt is merely the first")
    return (f"tied with {', '.join(names)}: evaluation S_ep within {TIE_S_EP:g} bit/s/Hz, which the test episodes "
            "cannot tell apart; R_opt is merely the higher of them")


def render_report(result: EvolutionResult) -> str:
    """A Markdown summary of a run: accounting, R_opt and the best reward per round."""
    a = result.accounting

    def pct(x: float | None) -> str:
        return "n/a" if x is None else f"{100 * x:.1f}%"

    status = result.status if result.error is None else f"{result.status}: {result.error}"
    lines = [f"# {result.method.upper()} reward evolution", "",
             f"- designer: {a['designer']}", f"- status: {status}",
             f"- LLM queries: {a['llm_queries']} (replies {a['replies']})",
             f"- tokens: {a['prompt_tokens']} prompt + {a['completion_tokens']} completion = {a['total_tokens']}",
             f"- executability rate: {pct(a['executability_rate'])} ({a['executable']}/{a['generated']})",
             f"- RLAC pass rate: {pct(a['rlac_pass_rate'])} ({a['rlac_passed']}/{a['rlac_checked']})",
             f"- candidates trained: {a['trained']}", f"- wall time: {a['wall_s']:.1f} s", ""]
    lines += ["## Best reward per round", "", "| round | R_i* | S_ep [bit/s/Hz] | PER_ep |", "|---|---|---|---|"]
    for r, b in zip(result.rounds, result.per_round_best):
        name = "round 0 (initial)" if r["round"] == 0 else f"iter {r['round']}"
        cells = ("-", "-", "-") if b is None else (b["name"], f"{b['S_ep']:.4g}", f"{b['PER_ep']:.4g}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("")
    if result.best_code is not None:
        m = result.best_metrics
        lines += [f"## R_opt = {result.best_name} (round {m['round']}; S_ep {m['S_ep']:.4g}, PER_ep {m['PER_ep']:.4g})",
                  ""]
        tied, updates = best_ties(result)
        if tied:
            lines += [tied_text(tied, updates), ""]
        lines += [f"policy: `{result.best_policy_dir}`", "", "```python", result.best_code.rstrip(), "```", ""]
    for r in result.rounds:
        lines += [f"## Round {r['round']}", ""]
        if r["best"] is not None:
            lines += [f"R_{r['round']}* = {r['best']['name']}:", "", "```python", r["best"]["code"].rstrip(), "```", ""]
        lines += ["| candidate | executable | RLAC | train | S_ep | PER_ep |", "|---|---|---|---|---|---|"]
        for c in r["candidates"]:
            rl = "-" if c["rlac_passed"] is None else ("pass" if c["rlac_passed"] else "fail")
            ex = "-" if c["executable"] is None else ("yes" if c["executable"] else f"no ({c['screen_stage']})")
            s = "-" if c["S_ep"] is None else f"{c['S_ep']:.4g}"
            p = "-" if c["PER_ep"] is None else f"{c['PER_ep']:.4g}"
            lines.append(f"| {c['name']} | {ex} | {rl} | {c['train_status'] or '-'} | {s} | {p} |")
        lines.append("")
        for kind in ("logic", "macro", "micro", "execution"):
            text = r["entry"]["feedback"].get(kind)
            if text:
                lines += [f"<details><summary>{kind} feedback</summary>", "", "```text", text.rstrip(), "```",
                          "", "</details>", ""]
    return "\n".join(lines)
