"""The claims table: one row per claim of the paper's Section VIII, with the paper's figure, ours with its
95 % interval, and a verdict computed from the stored per-layout values (never written by hand).

Each row's ``rule`` says how its verdict was reached; :data:`RULES` states the rules (the report prints them).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lere.experiments import paper_values
from lere.experiments.core import ExperimentOutput, Table
from lere.experiments.layouts import layout_of
from lere.experiments.metrics import crossed_interval, delta_drop, delta_gain
from lere.marl.evaluation import t_interval

__all__ = ["HOLDS", "FAILS", "OPEN", "MISSING", "RULES", "Claim", "compare", "compute_claims", "claims_table"]

HOLDS, FAILS, OPEN, MISSING = "holds", "does not hold", "not resolved at this budget", "not measured"
INSIDE, BELOW, ABOVE = "paper's value inside our interval", "our interval below the paper's", \
    "our interval above the paper's"
"""the magnitude readings: where the paper's figure lies against our 95 % interval of the same quantity"""

RULES: tuple[str, ...] = (
    "paired: both sides were tested on the same test seeds (UE layout, initial states, radio draws), so per "
    "training seed and test seed a - b is a paired sample (a side with one training seed, such as K-means-PPA, "
    "pairs with each of the other's). Where a side trained on several seeds, the 95 % Student-t interval of the "
    "mean difference carries both the training-seed spread and the test-seed noise (per user layout: variance "
    "of the training-seed means / seeds + variance of the test-seed means / test seeds, layouts weighted "
    "equally, Welch-Satterthwaite degrees of freedom); the row also shows the narrower interval over test "
    "seeds alone (training seeds averaged), which speaks for these trained policies only. With one training "
    "seed per side (or unequal numbers, which do not pair) the interval is the test-seed one. 'a > b' holds "
    "when the interval lies entirely above 0, does not hold when entirely below 0, and is not resolved "
    "otherwise (also when there is no interval).",
    "intervals: the sides were tested on different seeds (an evolution run's own test seeds): 'a > b' holds when "
    "a's 95 % interval of the mean over test seeds lies entirely above b's, does not hold when entirely below, "
    "and is not resolved when they overlap.",
    "count: LLM queries and tokens are exact counts: 'LERE uses fewer' holds when its count is smaller and does "
    "not hold otherwise; not measured when neither run queried an LLM (the offline designer).",
    "A claim over several comparisons (LERE-FM above every other policy) holds when each holds, does not hold "
    "when one does not, and is not resolved otherwise; its row shows the deciding comparison. 'not measured': "
    "the experiment is not in this report, or stored no per-seed values (no candidate trained).",
)


@dataclass(frozen=True)
class Claim:
    """One row of the claims table."""

    claim: str
    paper: str
    """the paper's figure(s) behind the claim"""
    ours: str
    """our figure(s), with the 95 % interval the verdict is read from"""
    rule: str
    verdict: str
    diff: float | None = None
    """mean of a - b (paired and intervals rules)"""
    diff_ci95: tuple[float, float] | None = None
    """95 % interval the verdict is read from (paired rule only)"""
    test_seed_diff_ci95: tuple[float, float] | None = None
    """95 % interval over test seeds alone, training seeds averaged (paired rule only)"""

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        for key in ("diff_ci95", "test_seed_diff_ci95"):
            data[key] = None if data[key] is None else list(data[key])
        return data


def _per_layout(sample: Mapping[str, Any], name: str) -> np.ndarray:
    """S_ep per test seed, averaged over training seeds."""
    values = np.asarray(sample["S_ep"], dtype=np.float64)
    if values.ndim != 2 or values.size == 0:
        raise ValueError(f"samples[{name!r}]['S_ep'] must be a non-empty list of per-training-seed lists of "
                         f"equal length, got shape {values.shape}")
    seeds = sample["test_seeds"]
    if seeds and len(seeds) != values.shape[1]:
        raise ValueError(f"samples[{name!r}]: {len(seeds)} test_seeds but {values.shape[1]} S_ep per training seed")
    return values.mean(axis=0)


def _strata(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[np.ndarray] | None:
    """a - b per user layout as (training seeds, the layout's test seeds) arrays; None when both sides hold one
    training seed or their numbers of training seeds differ (nothing to pair). A side with one training seed
    (K-means-PPA) pairs with each of the other's."""
    x, y = (np.asarray(s["S_ep"], dtype=np.float64) for s in (a, b))
    n_a, n_b = x.shape[0], y.shape[0]
    if max(n_a, n_b) < 2 or (n_a != n_b and min(n_a, n_b) != 1):
        return None
    layouts = np.array([layout_of(t) for t in a["test_seeds"]])
    d = x - y                                                            # (training seeds, test seeds)
    return [d[:, layouts == layout] for layout in dict.fromkeys(layouts)]


def magnitude(paper: float | None, ci: Sequence[float] | None) -> str:
    """The size reading of a claim: the paper's figure against our interval of the same quantity."""
    if paper is None:
        return "no paper figure"
    if ci is None:
        return "no interval"
    return BELOW if ci[1] < paper else ABOVE if ci[0] > paper else INSIDE


def _ci(values: np.ndarray) -> tuple[float, float] | None:
    lo, hi = t_interval(values)
    return None if np.isnan(lo) else (lo, hi)


def _seeds(n: int) -> str:
    return f"{n} test seed" + ("" if n == 1 else "s")


def _verdict(ci: tuple[float, float] | None) -> str:
    """'a > b' from the interval of a - b."""
    return OPEN if ci is None or ci[0] <= 0.0 <= ci[1] else HOLDS if ci[0] > 0.0 else FAILS


def _fmt_ci(ci: tuple[float, float] | None) -> str:
    return "no interval (one test seed)" if ci is None else f"[{ci[0]:.2f}, {ci[1]:.2f}]"


def compare(claim: str, paper: str, a: str, b: str, samples: Mapping[str, Mapping[str, Any]],
            prefix: str = "") -> Claim:
    """The claim "samples[a] has a higher S_ep than samples[b]" judged by the paired or the intervals rule."""
    missing = [k for k in (a, b) if k not in samples]
    if missing:
        return Claim(claim, paper, f"no stored per-layout S_ep for {', '.join(missing)}", "--", MISSING)
    x, y = _per_layout(samples[a], a), _per_layout(samples[b], b)
    seeds_a, seeds_b = list(samples[a]["test_seeds"]), list(samples[b]["test_seeds"])
    head = f"{prefix}{x.mean():.2f} vs {y.mean():.2f}"
    if seeds_a and seeds_a == seeds_b:
        d = x - y
        ci_test = _ci(d)
        strata = _strata(samples[a], samples[b])
        if strata is None:
            n_train = sorted({len(samples[a]["S_ep"]), len(samples[b]["S_ep"])})
            unpaired = "" if n_train == [1] else f" (training seeds {n_train[0]} vs {n_train[1]}: not paired)"
            return Claim(claim, paper, f"{head}; diff {d.mean():+.2f} {_fmt_ci(ci_test)}",
                         f"paired, {_seeds(d.size)}{unpaired}", _verdict(ci_test), float(d.mean()), ci_test, ci_test)
        mean, ci = crossed_interval(strata)
        n_train = max(s.shape[0] for s in strata)
        layouts = "" if len(strata) == 1 else f" on {len(strata)} layouts"
        return Claim(claim, paper, f"{head}; diff {mean:+.2f} {_fmt_ci(ci)} (test seeds alone {_fmt_ci(ci_test)})",
                     f"paired, {n_train} training seeds x {_seeds(d.size)}{layouts}", _verdict(ci), mean, ci, ci_test)
    ci_a, ci_b = _ci(x), _ci(y)
    if ci_a is None or ci_b is None:
        verdict = OPEN
    else:
        verdict = HOLDS if ci_a[0] > ci_b[1] else FAILS if ci_a[1] < ci_b[0] else OPEN
    return Claim(claim, paper, f"{prefix}{x.mean():.2f} {_fmt_ci(ci_a)} vs {y.mean():.2f} {_fmt_ci(ci_b)}",
                 f"intervals, {x.size} vs {_seeds(y.size)} (different seeds)", verdict,
                 float(x.mean() - y.mean()))


def _all_of(claim: str, paper: str, parts: Sequence[Claim]) -> Claim:
    """One claim over several comparisons; shows the comparison that decides it."""
    for verdict in (MISSING, FAILS, OPEN):
        deciding = next((p for p in parts if p.verdict == verdict), None)
        if deciding is not None:
            break
    else:  # every part holds: the closest one
        deciding = min(parts, key=lambda p: p.diff_ci95[0] if p.diff_ci95 else p.diff)
    return Claim(claim, paper, f"{deciding.claim}: {deciding.ours}", deciding.rule, deciding.verdict,
                 deciding.diff, deciding.diff_ci95, deciding.test_seed_diff_ci95)


def _pct(ratio: float, digits: int = 1) -> str:
    return f"{ratio:.{digits}f} %"


def _cross_eval_claims(s: Mapping[str, Mapping[str, Any]]) -> list[Claim]:
    paper = paper_values.CROSS_EVAL
    fm_rows = {name: row["S_FM"] for name, row in paper.items()}
    others = [name for name in paper if name != "LERE-FM"]
    runner_up = max(others, key=lambda n: fm_rows[n])
    parts = [compare(f"vs {name}", "", "LERE-FM:fm", f"{name}:fm", s) for name in others]
    rows = [_all_of("LERE-FM has the highest FM-test S_ep",
                    f"{fm_rows['LERE-FM']:.2f} vs {fm_rows[runner_up]:.2f} (runner-up {runner_up})", parts)]
    for method in ("Human", "EUREKA", "LERE"):
        im = f"{method}-IM"
        prefix = ""
        if f"{im}:im" in s and f"{im}:fm" in s:
            s_im, s_fm = (_per_layout(s[k], k).mean() for k in (f"{im}:im", f"{im}:fm"))
            prefix = f"Delta_drop {_pct(delta_drop(s_im, s_fm))}; S_IM vs S_FM "
        rows.append(compare(f"{im} drops under FM tests (Delta_drop > 0)", _pct(paper[im]["drop"], 2),
                            f"{im}:im", f"{im}:fm", s, prefix))
    for method in ("Human", "EUREKA", "LERE"):
        im, fm = f"{method}-IM", f"{method}-FM"
        prefix = ""
        if f"{fm}:fm" in s and f"{im}:fm" in s:
            s_fm, s_im = (_per_layout(s[k], k).mean() for k in (f"{fm}:fm", f"{im}:fm"))
            prefix = f"Delta_gain {_pct(delta_gain(s_fm, s_im))}; "
        rows.append(compare(f"{fm} beats {im} under FM tests (Delta_gain > 0)",
                            f"{_pct(paper[fm]['gain'], 2)} ({fm_rows[fm]:.2f} vs {fm_rows[im]:.2f})",
                            f"{fm}:fm", f"{im}:fm", s, prefix))
    for a, b in (("LERE-FM", "EUREKA-FM"), ("EUREKA-FM", "Human-FM")):
        rows.append(compare(f"{a} > {b} (FM tests)", f"{fm_rows[a]:.2f} vs {fm_rows[b]:.2f}", f"{a}:fm", f"{b}:fm", s))
    return rows


def _ablation_claims(s: Mapping[str, Mapping[str, Any]]) -> list[Claim]:
    paper = paper_values.ABLATION
    return [compare(f"Full LERE beats {name}", f"{paper['Full LERE']['S_ep']:.2f} vs {paper[name]['S_ep']:.2f}",
                    "Full LERE:fm", f"{name}:fm", s)
            for name in paper if name != "Full LERE"]


def _efficiency_claims(efficiency: ExperimentOutput | None) -> list[Claim]:
    paper = paper_values.EFFICIENCY
    table = None if efficiency is None else next((t for t in efficiency.tables if t.name == "efficiency"), None)
    rows = []
    for what, column, key in (("queries", "LLM queries", "queries"), ("tokens", "tokens", "tokens")):
        claim = f"LERE needs fewer LLM {what} than EUREKA"
        figure = f"{paper['LERE'][key]:,} vs {paper['EUREKA'][key]:,}"
        if table is None:
            rows.append(Claim(claim, figure, "no efficiency experiment in this report", "--", MISSING))
            continue
        col, queries = table.columns.index(column), table.columns.index("LLM queries")
        counts = {row[0]: row[col] for row in table.rows}  # means over layouts when pooled
        lere, eureka = counts["LERE"], counts["EUREKA"]
        if sum(row[queries] for row in table.rows) == 0:
            rows.append(Claim(claim, figure, f"{lere:,} vs {eureka:,} (offline designer: no LLM queried)", "count",
                              MISSING))
            continue
        rows.append(Claim(claim, figure, f"{lere:,} vs {eureka:,}", "count", HOLDS if lere < eureka else FAILS,
                          float(lere - eureka)))
    return rows


def compute_claims(outputs: Mapping[str, ExperimentOutput]) -> list[Claim]:
    """Every claim row from the experiments' stored samples and tables (an experiment not run: not measured)."""
    cross = outputs["cross_eval"].samples if "cross_eval" in outputs else {}
    ablation = outputs["ablation"].samples if "ablation" in outputs else {}
    rows = _cross_eval_claims(cross) + _ablation_claims(ablation) + _efficiency_claims(outputs.get("efficiency"))
    rows.append(compare("LERE-FM beats K-means-PPA (FM tests, N = 6)", "Fig. test-1 (not tabulated)",
                        "LERE-FM:fm", "K-means-PPA:fm", cross))
    if "cross_eval_episode" in outputs:  # beyond the paper: a new user layout every episode
        rows.append(compare("LERE-FM beats K-means-PPA with a new user layout every episode (beyond the paper)",
                            "not studied", "LERE-FM:fm", "K-means-PPA:fm", outputs["cross_eval_episode"].samples))
    return rows


def claims_table(claims: Sequence[Claim]) -> Table:
    """The claims as a report table."""
    return Table(name="claims", caption="The paper's claims and whether our results support them: S_ep in "
                                        "bit/s/Hz (rules: paired, intervals, count; see below)",
                 columns=["claim", "paper", "ours (95 % interval)", "rule", "verdict"],
                 rows=[[c.claim, c.paper, c.ours, c.rule, c.verdict] for c in claims])
