"""The claims table: one row per claim of the paper's Section VIII, with the paper's figure, ours with its
95 % intervals, and two verdicts computed from the stored per-layout values (never written by hand):

* the **direction** (:data:`HOLDS` / :data:`FAILS` / :data:`OPEN`): is the paired difference a - b above 0?
* the **magnitude**: the paper's figure of the claim's relative quantity (a ratio a / b, a Delta_drop or a
  Delta_gain in percent, a ratio of counts) against our 95 % interval of the same quantity (:func:`magnitude`:
  inside it, or our interval entirely below or above it).

A comparison is a claim only when both sides were trained on the same budget (learner, its configuration,
episodes, slots, realizations, training seeds; :func:`lere.experiments.core.budget_of`) and tested on the same
seeds; otherwise the row says :data:`UNEQUAL`. A row whose trained policies did not level off
(:func:`lere.experiments.metrics.levelled_off` on their learning curves) says :data:`NOT_CONVERGED` instead of
a direction. Each row's ``rule`` says how its verdicts were reached; :data:`RULES` states the rules.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lere.experiments import paper_values
from lere.experiments.core import ExperimentOutput, Table
from lere.experiments.layouts import layout_of
from lere.experiments.metrics import (crossed_interval, delta_drop_interval, delta_gain_interval, levelled_off,
                                     ratio_interval)
from lere.marl.evaluation import t_interval

__all__ = ["HOLDS", "FAILS", "OPEN", "MISSING", "UNEQUAL", "NOT_CONVERGED", "INSIDE", "BELOW", "ABOVE", "RULES",
           "Claim", "compare", "compute_claims", "claims_table", "magnitude", "weak_policies", "below_baselines_verdict",
           "flight_trend_counts", "POLICY_NOTE"]

HOLDS, FAILS, OPEN, MISSING = "holds", "does not hold", "not resolved at this budget", "not measured"
UNEQUAL = "not a claim: unequal budgets"
NOT_CONVERGED = "not converged"
INSIDE, BELOW, ABOVE = "paper's value inside our interval", "our interval below the paper's", \
    "our interval above the paper's"
"""the magnitude readings: where the paper's figure lies against our 95 % interval of the same quantity"""

POLICY_NOTE = ("-paper: the reward the paper published, transcribed (LERE-paper: its final R_opt; EUREKA-paper: the "
               "EUREKA reward of its Section VIII-B); -ours: the best reward our evolution loop found (LERE-ours: "
               "our LERE loop, EUREKA-ours: our EUREKA loop), retrained at the main budget on every training seed")
"""what the policy families' suffixes mean (the report prints it under the claims)"""

RULES: tuple[str, ...] = (
    "direction: both sides were tested on the same test seeds (UE layout, initial states, radio draws), so per "
    "training seed and test seed a - b is a paired sample (a side with one training seed, such as K-means-PPA, "
    "pairs with each of the other's). The 95 % Student-t interval of the mean difference carries both the "
    "training-seed spread and the test-seed noise (per user layout: variance of the training-seed means / seeds + "
    "variance of the test-seed means / test seeds, layouts weighted equally, Welch-Satterthwaite degrees of "
    "freedom); the narrower interval over test seeds alone, which speaks for these trained policies only, is "
    "shown beside it. 'a > b' holds when the interval lies entirely above 0, does not hold when entirely below, "
    "and is not resolved otherwise.",
    "magnitude: the claim's relative quantity (a / b, Delta_drop = 100 (1 - S_FM / S_IM), Delta_gain = "
    "100 (S_FM,FM-trained / S_FM,IM-trained - 1), or a ratio of counts) with a 95 % interval by the delta method "
    "on the same cells and the same crossed variance (lere.experiments.metrics.ratio_interval), read against the "
    "paper's figure of the same quantity: inside our interval, or our interval entirely below or above it. A "
    "direction that holds with our interval below the paper's is an effect of a smaller size than the paper's.",
    "budgets: both trained sides must share the learner and its configuration, episodes, slots per episode, "
    "Monte Carlo realizations and training seeds, and the test realizations (an untrained baseline only the "
    "last); otherwise the row is not a claim. converged: every trained policy's learning curve (test S_ep at the "
    "periodic evaluations, seeds apart from the tests) has levelled off (no rise of 5 % or more over its last "
    "quarter is supported by the data, lere.experiments.metrics.levelled_off); a row whose policies did not says "
    "'not converged' instead of a direction, and 'not shown' marks curves too short to tell.",
    "count: LLM queries and tokens are exact counts: 'LERE uses fewer' holds when its count is smaller and does "
    "not hold otherwise; not measured when neither run queried an LLM (the offline designer).",
    "A claim over several comparisons (LERE-FM above every other policy) holds when each holds, does not hold "
    "when one does not, and is not resolved otherwise; its row shows the deciding comparison (the first that "
    "does not hold, else the first unresolved, else the closest: the smallest lower bound of a - b). 'not "
    "measured': the experiment is not in this report, or produced nothing to compare (no candidate trained).",
)


@dataclass(frozen=True)
class Claim:
    """One row of the claims table."""

    claim: str
    paper: str
    """the paper's figure(s) behind the claim"""
    ours: str
    """our figure(s), with the intervals the verdicts are read from"""
    rule: str
    verdict: str
    """the direction (or why there is none: not measured, unequal budgets, not converged)"""
    magnitude: str = "--"
    """the paper's figure of the relative quantity against our interval of it"""
    budgets: str = "--"
    """the training budgets of the two sides"""
    converged: str = "--"
    """whether the trained policies behind the row levelled off: yes, no, not shown"""
    quantity: str | None = None
    """the relative quantity of the magnitude reading: "a / b", "Delta_drop %", "Delta_gain %", "count ratio\""""
    value: float | None = None
    value_ci95: tuple[float, float] | None = None
    paper_value: float | None = None
    diff: float | None = None
    """mean of a - b (paired rule)"""
    diff_ci95: tuple[float, float] | None = None
    """95 % interval the direction is read from"""
    test_seed_diff_ci95: tuple[float, float] | None = None
    """95 % interval over test seeds alone, training seeds averaged"""
    equal_budgets: bool | None = None
    """both sides trained on the same budget (None: not recorded, or nothing compared)"""

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        for key in ("value_ci95", "diff_ci95", "test_seed_diff_ci95"):
            data[key] = None if data[key] is None else list(data[key])
        return data


def magnitude(paper: float | None, ci: Sequence[float] | None) -> str:
    """The size reading of a claim: the paper's figure against our interval of the same quantity."""
    if paper is None:
        return "no paper figure"
    if ci is None:
        return "no interval"
    return BELOW if ci[1] < paper else ABOVE if ci[0] > paper else INSIDE


def _values(sample: Mapping[str, Any], name: str) -> np.ndarray:
    """S_ep as (training seeds, test seeds), checked."""
    values = np.asarray(sample["S_ep"], dtype=np.float64)
    if values.ndim != 2 or values.size == 0:
        raise ValueError(f"samples[{name!r}]['S_ep'] must be a non-empty list of per-training-seed lists of "
                         f"equal length, got shape {values.shape}")
    seeds = sample["test_seeds"]
    if seeds and len(seeds) != values.shape[1]:
        raise ValueError(f"samples[{name!r}]: {len(seeds)} test_seeds but {values.shape[1]} S_ep per training seed")
    return values


def _paired(a: Mapping[str, Any], b: Mapping[str, Any], x: np.ndarray, y: np.ndarray) \
        -> list[tuple[np.ndarray, np.ndarray]] | None:
    """Per user layout, the (training seeds, test seeds) cells of both sides; a side with one training seed is
    repeated for each of the other's. None when the numbers of training seeds differ otherwise."""
    n_a, n_b = x.shape[0], y.shape[0]
    if n_a != n_b and min(n_a, n_b) != 1:
        return None
    n = max(n_a, n_b)
    x, y = np.broadcast_to(x, (n, x.shape[1])), np.broadcast_to(y, (n, y.shape[1]))
    layouts = np.array([layout_of(t) for t in a["test_seeds"]])
    return [(x[:, layouts == layout], y[:, layouts == layout]) for layout in dict.fromkeys(layouts)]


def _ci(values: np.ndarray) -> tuple[float, float] | None:
    lo, hi = t_interval(values)
    return None if np.isnan(lo) else (lo, hi)


def _fmt_ci(ci: Sequence[float] | None, digits: int = 2) -> str:
    return "no interval" if ci is None else f"[{ci[0]:+.{digits}f}, {ci[1]:+.{digits}f}]"


def _verdict(ci: tuple[float, float] | None) -> str:
    """'a > b' from the interval of a - b."""
    return OPEN if ci is None or ci[0] <= 0.0 <= ci[1] else HOLDS if ci[0] > 0.0 else FAILS


def budget_text(budget: Mapping[str, Any] | None) -> str:
    """A budget record (:func:`lere.experiments.core.budget_of`) in words."""
    if budget is None:
        return "not recorded"
    if not budget.get("trained", True):
        return f"untrained, tested at R = {budget['eval_realizations']}"
    seeds = budget["training_seeds"]
    return (f"{budget['learner']} learner ({budget['learner_config']}), {budget['episodes']} episodes x "
            f"{budget['episode_length']} slots, R = {budget['realizations']}/{budget['eval_realizations']}, "
            f"{len(seeds)} training seed{'s' if len(seeds) != 1 else ''}")


def _budgets(a: Mapping[str, Any], b: Mapping[str, Any]) -> tuple[bool | None, str]:
    """Whether the two sides' budgets match, and the row's budget text."""
    ba, bb = a.get("budget"), b.get("budget")
    if ba is None or bb is None:
        return None, f"{budget_text(ba)}; {budget_text(bb)}"
    trained = [x for x in (ba, bb) if x.get("trained", True)]
    if len(trained) == 2:
        equal = ba == bb
    else:
        equal = ba["eval_realizations"] == bb["eval_realizations"]
    text = f"both: {budget_text(ba)}" if ba == bb else f"{budget_text(ba)}; {budget_text(bb)}"
    return equal, text


def _convergence(*sides: Mapping[str, Any]) -> tuple[bool | None, str]:
    """Whether every trained side's learning curves levelled off (None: too short to tell, or not recorded)."""
    states = []
    for side in sides:
        if not (side.get("budget") or {}).get("trained", True):
            continue  # an untrained baseline has no curve
        curves = side.get("curves")
        if not curves:
            states.append(None)
            continue
        points = min(len(c) for c in curves)  # a resumed run may hold one evaluation more
        states.append(levelled_off([c[:points] for c in curves])["levelled"] if points else None)
    if not states:
        return True, "untrained"
    if any(s is False for s in states):
        return False, "no"
    if any(s is None for s in states):
        return None, "not shown"
    return True, "yes"


def _relative(kind: str, cells: list[tuple[np.ndarray, np.ndarray]]) \
        -> tuple[float | None, tuple[float, float] | None]:
    """The relative quantity of a comparison a vs b and its interval; (None, None) when its denominator's mean
    is not positive."""
    a, b = [x for x, _ in cells], [y for _, y in cells]
    if np.mean([c.mean() for c in (a if kind == "Delta_drop %" else b)]) <= 0.0:
        return None, None
    if kind == "a / b":
        return ratio_interval(a, b)
    if kind == "Delta_drop %":           # a = S_IM, b = S_FM of the same IM-trained policy
        return delta_drop_interval(a, b)
    if kind == "Delta_gain %":           # a = FM-trained, b = IM-trained, both under FM tests
        return delta_gain_interval(a, b)
    raise ValueError(f"kind must be 'a / b', 'Delta_drop %' or 'Delta_gain %', got {kind!r}")


def _fmt_value(kind: str, value: float | None, ci: tuple[float, float] | None) -> str:
    if value is None:
        return f"{kind}: undefined (denominator 0)"
    if kind == "a / b":
        return f"a / b {value:.2f} {'no interval' if ci is None else f'[{ci[0]:.2f}, {ci[1]:.2f}]'}"
    name = kind.split()[0]
    return f"{name} {value:+.1f} % {_fmt_ci(ci, 1)}"


def compare(claim: str, paper: str, a: str, b: str, samples: Mapping[str, Mapping[str, Any]], *,
            kind: str = "a / b", paper_value: float | None = None, where: str = "") -> Claim:
    """The claim "samples[a] has a higher S_ep than samples[b]": the direction from the paired difference, the
    magnitude from the relative quantity ``kind`` against ``paper_value``. ``where`` names the experiment that
    would provide a missing side."""
    missing = [k.rsplit(":", 1)[0] for k in (a, b) if k not in samples]
    if missing:
        source = f" (experiment {where} not in this report)" if where else ""
        return Claim(claim, paper, f"no results for {', '.join(missing)}{source}", "--", MISSING)
    x, y = _values(samples[a], a), _values(samples[b], b)
    seeds_a, seeds_b = list(samples[a]["test_seeds"]), list(samples[b]["test_seeds"])
    equal, budgets = _budgets(samples[a], samples[b])
    converged, conv_text = _convergence(samples[a], samples[b])
    head = f"{x.mean():.2f} vs {y.mean():.2f}"
    if not seeds_a or seeds_a != seeds_b:
        return Claim(claim, paper, f"{head} (tested on different seeds: not paired)", "--", UNEQUAL,
                     budgets=budgets, converged=conv_text, equal_budgets=equal)
    cells = _paired(samples[a], samples[b], x, y)
    if cells is None:
        return Claim(claim, paper, f"{head} (training seeds {x.shape[0]} vs {y.shape[0]}: not paired)", "--",
                     UNEQUAL, budgets=budgets, converged=conv_text, equal_budgets=equal)
    diff_strata = [xs - ys for xs, ys in cells]
    ci_test = _ci(np.concatenate([d.mean(axis=0) for d in diff_strata]))
    mean, ci = crossed_interval(diff_strata)
    value, value_ci = _relative(kind, cells)
    n_train = cells[0][0].shape[0]
    n_tests = sum(xs.shape[1] for xs, _ in cells)
    layouts = "" if len(cells) == 1 else f" on {len(cells)} layouts"
    rule = f"paired, {n_train} training seed{'s' if n_train != 1 else ''} x {n_tests} test seed" \
           f"{'s' if n_tests != 1 else ''}{layouts}"
    seeds_ci = "" if ci == ci_test else f" (test seeds alone {_fmt_ci(ci_test)})"
    ours = f"{head}; diff {mean:+.2f} {_fmt_ci(ci)}{seeds_ci}; {_fmt_value(kind, value, value_ci)}"
    verdict = _verdict(ci)
    size = magnitude(paper_value, value_ci)
    if equal is False:
        verdict = size = UNEQUAL
    elif converged is False:
        verdict = size = NOT_CONVERGED
    return Claim(claim, paper, ours, rule, verdict, size, budgets, conv_text, kind, value, value_ci, paper_value,
                 mean, ci, ci_test, equal)


def _all_of(claim: str, paper: str, parts: Sequence[Claim]) -> Claim:
    """One claim over several comparisons; shows the comparison that decides it and why."""
    why = {MISSING: "is not measured", UNEQUAL: "has unequal budgets", NOT_CONVERGED: "did not converge",
           FAILS: "does not hold", OPEN: "is unresolved"}
    for verdict in (MISSING, UNEQUAL, NOT_CONVERGED, FAILS, OPEN):
        deciding = next((p for p in parts if p.verdict == verdict), None)
        if deciding is not None:
            reason = f"the first comparison that {why[verdict]}"
            break
    else:  # every part holds: the closest one
        deciding = min(parts, key=lambda p: p.diff_ci95[0] if p.diff_ci95 else p.diff)
        reason = "every comparison holds; the closest (smallest lower bound of a - b)"
    return Claim(claim, paper, f"{deciding.claim} ({reason}): {deciding.ours}", deciding.rule, deciding.verdict,
                 deciding.magnitude, deciding.budgets, deciding.converged, deciding.quantity, deciding.value,
                 deciding.value_ci95, deciding.paper_value, deciding.diff, deciding.diff_ci95,
                 deciding.test_seed_diff_ci95, deciding.equal_budgets)


def _pct(value: float) -> str:
    return f"{value:.2f} %"


# Our policy families and the paper's row each one is read against (Table cross_eval).
READINGS: tuple[tuple[str, dict[str, str]], ...] = (
    ("the paper's rewards", {"Human": "Human", "EUREKA": "EUREKA-paper", "LERE": "LERE-paper"}),
    ("our loops' rewards", {"Human": "Human", "EUREKA": "EUREKA-ours", "LERE": "LERE-ours"}),
)


def _cross_eval_claims(s: Mapping[str, Mapping[str, Any]]) -> list[Claim]:
    paper = paper_values.CROSS_EVAL
    rows = []
    for reading, names in READINGS:
        def ours(method: str, motion: str) -> str:
            return f"{names[method]}-{motion}"

        tag = f" [{reading}]"
        others = [(m, mo) for m in names for mo in ("IM", "FM") if (m, mo) != ("LERE", "FM")]
        parts = [compare(f"vs {ours(m, mo)}", "", f"{ours('LERE', 'FM')}:fm", f"{ours(m, mo)}:fm", s,
                         paper_value=paper["LERE-FM"]["S_FM"] / paper[f"{m}-{mo}"]["S_FM"], where="cross_eval")
                 for m, mo in others]
        runner_up = max((n for n in paper if n != "LERE-FM"), key=lambda n: paper[n]["S_FM"])
        rows.append(_all_of(f"LERE-FM has the highest FM-test S_ep{tag}",
                            f"{paper['LERE-FM']['S_FM']:.2f} vs {paper[runner_up]['S_FM']:.2f} (its runner-up "
                            f"{runner_up})", parts))
        for method in names:
            rows.append(compare(f"{method}-IM drops under FM tests (Delta_drop > 0){tag}",
                                f"Delta_drop {_pct(paper[f'{method}-IM']['drop'])}", f"{ours(method, 'IM')}:im",
                                f"{ours(method, 'IM')}:fm", s, kind="Delta_drop %",
                                paper_value=paper[f"{method}-IM"]["drop"], where="cross_eval"))
        for method in names:
            fm, im = f"{method}-FM", f"{method}-IM"
            rows.append(compare(f"{fm} beats {im} under FM tests (Delta_gain > 0){tag}",
                                f"Delta_gain {_pct(paper[fm]['gain'])} ({paper[fm]['S_FM']:.2f} vs "
                                f"{paper[im]['S_FM']:.2f})", f"{ours(method, 'FM')}:fm", f"{ours(method, 'IM')}:fm",
                                s, kind="Delta_gain %", paper_value=paper[fm]["gain"], where="cross_eval"))
        for a, b in (("LERE", "EUREKA"), ("EUREKA", "Human")):
            pa, pb = paper[f"{a}-FM"]["S_FM"], paper[f"{b}-FM"]["S_FM"]
            rows.append(compare(f"{a}-FM > {b}-FM (FM tests){tag}", f"{pa:.2f} vs {pb:.2f} (a / b {pa / pb:.2f})",
                                f"{ours(a, 'FM')}:fm", f"{ours(b, 'FM')}:fm", s, paper_value=pa / pb,
                                where="cross_eval"))
    return rows


def _ablation_claims(s: Mapping[str, Mapping[str, Any]]) -> list[Claim]:
    paper = paper_values.ABLATION
    full = paper["Full LERE"]["S_ep"]
    rows = []
    for name, full_key in (("Only Global", "LERE-paper"), ("Only Local", "LERE-paper"), ("w/o Macro", "LERE-ours"),
                           ("w/o Micro", "LERE-ours"), ("w/o Logic", "LERE-ours")):
        reading = "the paper's R_opt and its parts" if full_key == "LERE-paper" else \
            "our loop and its variants, each best reward retrained"
        rows.append(compare(f"Full LERE beats {name} [{reading}]",
                            f"{full:.2f} vs {paper[name]['S_ep']:.2f} (a / b {full / paper[name]['S_ep']:.2f})",
                            f"{full_key}-FM:fm", f"{name}-FM:fm", s, paper_value=full / paper[name]["S_ep"],
                            where="ablation"))
    return rows


def _efficiency_claims(efficiency: ExperimentOutput | None) -> list[Claim]:
    paper = paper_values.EFFICIENCY
    table = None if efficiency is None else next((t for t in efficiency.tables if t.name == "efficiency"), None)
    rows = []
    for what, column, key in (("queries", "LLM queries", "queries"), ("tokens", "tokens", "tokens")):
        claim = f"LERE needs fewer LLM {what} than EUREKA"
        ratio = paper["LERE"][key] / paper["EUREKA"][key]
        figure = f"{paper['LERE'][key]:,} vs {paper['EUREKA'][key]:,} (ratio {ratio:.3f})"
        if table is None:
            rows.append(Claim(claim, figure, "no results (experiment efficiency not in this report)", "--", MISSING))
            continue
        col, queries = table.columns.index(column), table.columns.index("LLM queries")
        counts = {row[0]: row[col] for row in table.rows}  # means over layouts when pooled
        lere, eureka = counts["LERE"], counts["EUREKA"]
        if sum(row[queries] for row in table.rows) == 0:
            rows.append(Claim(claim, figure, f"{lere:,} vs {eureka:,} (offline designer: no LLM queried)", "count",
                              MISSING))
            continue
        ours = lere / eureka if eureka else None
        size = "no ratio (EUREKA used none)" if ours is None else \
            ("our ratio below the paper's" if ours < ratio else "our ratio above the paper's" if ours > ratio
             else "equal to the paper's ratio")
        rows.append(Claim(claim, figure, f"{lere:,} vs {eureka:,}" + ("" if ours is None else f" (ratio {ours:.3f})"),
                          "count", HOLDS if lere < eureka else FAILS, size, quantity="count ratio", value=ours,
                          paper_value=ratio, diff=float(lere - eureka)))
    return rows


def compute_claims(outputs: Mapping[str, ExperimentOutput]) -> list[Claim]:
    """Every claim row from the experiments' stored samples and tables (an experiment not run: not measured)."""
    cross = outputs["cross_eval"].samples if "cross_eval" in outputs else {}
    ablation = dict(outputs["ablation"].samples) if "ablation" in outputs else {}
    for key in ("LERE-paper-FM:fm", "LERE-ours-FM:fm"):  # Full LERE is the cross_eval policy of the same job
        if key in cross:
            ablation.setdefault(key, cross[key])
    rows = _cross_eval_claims(cross) + _ablation_claims(ablation) + _efficiency_claims(outputs.get("efficiency"))
    for name in ("LERE-paper", "LERE-ours"):
        rows.append(compare(f"{name}-FM beats K-means-PPA (FM tests, N = 6)", "Fig. test-1 (not tabulated)",
                            f"{name}-FM:fm", "K-means-PPA:fm", cross, where="cross_eval"))
    if "cross_eval_episode" in outputs:  # beyond the paper: a new user layout every episode
        rows.append(compare("LERE-paper-FM beats K-means-PPA with a new user layout every episode (beyond the "
                            "paper)", "not studied", "LERE-paper-FM:fm", "K-means-PPA:fm",
                            outputs["cross_eval_episode"].samples, where="cross_eval"))
    return rows


def weak_policies(table: Table) -> tuple[list[str], float] | None:
    """From an oracle table (policy, S_ep, ...): the FM-trained policies scoring below the better of the random and
    hover baselines, and that floor; None when the table has neither baseline."""
    rows = {row[0]: row[1] for row in table.rows}
    floors = [rows[k] for k in ("Random", "Hover") if k in rows]
    if not floors:
        return None
    floor = max(floors)
    return [k for k, v in rows.items() if k.endswith("-FM") and v < floor], floor


def below_baselines_verdict(outputs: Mapping[str, ExperimentOutput]) -> str | None:
    """The verdict on the oracle table's FM-trained policies when some score below the random/hover floor
    (:func:`weak_policies`): they have not learned the task, which the reward-design claims then rest on; None
    when none do or there is no oracle table."""
    table = next((t for t in outputs["oracle"].tables if t.name == "oracle"), None) if "oracle" in outputs else None
    weak = None if table is None else weak_policies(table)
    if weak is None or not weak[0]:
        return None
    names, floor = weak
    return (f"At this budget the MADDPG policies {names} score below the random/hover baselines ({floor:.2f} "
            "bit/s/Hz): they have not learned the task, so the claims table's reward-design comparisons compare "
            "near-untrained policies.")


def flight_trend_counts(table: Table) -> dict[str, tuple[int, int]]:
    """From the flight study's trend table: per profile column ("ours-paper", "ours-px4"), how many of the paper's
    trends our model shows, of how many (the trend rows are those the paper marks "yes"; summary rows are not)."""
    trend_rows = [row for row in table.rows if row[1] == "yes"]
    return {col: (sum(str(row[i]).startswith("yes") for row in trend_rows), len(trend_rows))
            for i, col in enumerate(table.columns) if col.startswith("ours")}


def claims_table(claims: Sequence[Claim]) -> Table:
    """The claims as a report table."""
    return Table(name="claims", caption="The paper's claims and whether our results support them: S_ep in "
                                        "bit/s/Hz; direction and magnitude verdicts (rules below)",
                 columns=["claim", "paper", "ours (95 % intervals)", "budgets", "rule", "converged", "direction",
                          "magnitude"],
                 rows=[[c.claim, c.paper, c.ours, c.budgets, c.rule, c.converged, c.verdict, c.magnitude]
                       for c in claims])
