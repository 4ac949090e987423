"""The claims table is computed from the experiments' stored per-layout values: synthetic stored results
(no training), verdicts checked against hand-computed Student-t intervals, and flipped by the numbers."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

from lere.experiments.claims import (BELOW, FAILS, HOLDS, INSIDE, MISSING, NOT_CONVERGED, OPEN, UNEQUAL,
                                    below_baselines_verdict, compare, compute_claims, flight_trend_counts, magnitude,
                                    weak_policies)
from lere.experiments.core import ExperimentOutput, Table
from lere.experiments.report import write_report

SEEDS = [10_000, 10_001, 10_002]
# t(0.975, 2) = 4.302653; with differences (d, d+1, d+2) the sd is 1 and the half-width 4.302653 / sqrt(3) = 2.4841
HALF = 2.4841


BUDGET = {"trained": True, "learner": "shared", "learner_config": "abcd1234", "episodes": 300, "episode_length": 40,
          "realizations": 100, "eval_realizations": 500}


def sample(*per_seed, seeds=SEEDS, budget="auto", curves=None):
    """A stored sample; by default trained on BUDGET with levelled learning curves."""
    n = len(per_seed)
    if budget == "auto":
        budget = {**BUDGET, "training_seeds": list(range(n))}
    if curves is None and budget is not None and budget.get("trained", True):
        curves = [[4.0, 5.0, 5.5, 5.6, 5.6, 5.6, 5.6, 5.6]] * n
    return {"test_seeds": list(seeds), "S_ep": [list(v) for v in per_seed], "budget": budget, "curves": curves}


UNTRAINED = {"trained": False, "eval_realizations": 500}
FAMILIES = {"Human": "Human", "EUREKA": "EUREKA-paper", "LERE": "LERE-paper"}


def cross_eval(lere_fm=(9.0, 9.0, 9.0), families=FAMILIES):
    """Stored cross_eval samples: IM-trained policies drop under FM, FM training gains, LERE > EUREKA > Human."""
    s = {}
    for i, method in enumerate(("Human", "EUREKA", "LERE")):
        name = families[method]
        s[f"{name}-IM:im"] = sample([5.0 + i, 5.0 + i, 5.0 + i])
        s[f"{name}-IM:fm"] = sample([2.0 + i, 2.5 + i, 3.0 + i])
        s[f"{name}-FM:fm"] = sample([4.0 + i, 4.0 + i, 4.0 + i])
    s[f"{families['LERE']}-FM:fm"] = sample(lere_fm)
    s["K-means-PPA:fm"] = sample([6.0, 6.0, 6.0], budget=UNTRAINED)
    return ExperimentOutput(key="cross_eval", title="cross", samples=s)


def by_claim(claims):
    return {c.claim: c for c in claims}


def test_paired_interval_matches_the_student_t_interval_and_flips_with_the_numbers():
    s = {"a:fm": sample([3.0, 4.0, 5.0]), "b:fm": sample([1.0, 1.0, 1.0])}  # differences 2, 3, 4
    c = compare("a > b", "--", "a:fm", "b:fm", s)
    assert c.verdict == HOLDS and c.rule == "paired, 1 training seed x 3 test seeds"
    assert c.diff == pytest.approx(3.0) and c.diff_ci95 == pytest.approx((3.0 - HALF, 3.0 + HALF), abs=1e-4)
    s["b:fm"] = sample([2.0, 2.0, 2.0])  # differences 1, 2, 3: the interval [-0.48, 4.48] straddles 0
    assert compare("a > b", "--", "a:fm", "b:fm", s).verdict == OPEN
    s["b:fm"] = sample([7.0, 8.0, 9.0])  # differences -4 each: entirely below 0
    assert compare("a > b", "--", "a:fm", "b:fm", s).verdict == FAILS


def crossed(d, level_t):
    """mean, half-width of the crossed interval of one (training seeds, test seeds) array, by hand"""
    d = np.asarray(d, dtype=float)
    s, t = d.shape
    v_seed, v_test = d.mean(axis=1).var(ddof=1) / s, d.mean(axis=0).var(ddof=1) / t
    dof = (v_seed + v_test) ** 2 / (v_seed ** 2 / (s - 1) + v_test ** 2 / (t - 1))
    return d.mean(), level_t(dof) * np.sqrt(v_seed + v_test)


def test_several_training_seeds_widen_the_interval_by_their_spread():
    # a's training seeds score 2 and 4 above b on average: the spread between them enters the interval
    s = {"a:fm": sample([1.0, 2.0, 3.0], [3.0, 4.0, 5.0]), "b:fm": sample([0.0, 0.0, 0.0], budget=UNTRAINED)}
    c = compare("a > b", "--", "a:fm", "b:fm", s)
    assert c.rule == "paired, 2 training seeds x 3 test seeds"
    # v_seed = var(2, 4) / 2 = 1, v_test = var(2, 3, 4) / 3 = 1/3; Satterthwaite dof = (4/3)^2 / (1 + 1/18)
    dof = (4 / 3) ** 2 / (1.0 + (1 / 3) ** 2 / 2)
    half = stats.t.ppf(0.975, dof) * np.sqrt(4 / 3)
    assert c.diff_ci95 == pytest.approx((3.0 - half, 3.0 + half), abs=1e-9) and c.verdict == OPEN
    # over test seeds alone (seeds averaged first: 2, 3, 4) the narrow interval of the test above
    assert c.test_seed_diff_ci95 == pytest.approx((3.0 - HALF, 3.0 + HALF), abs=1e-4)
    assert "(test seeds alone [+0.52, +5.48])" in c.ours
    # three training seeds that agree (3.5, 4, 4.5 above b) resolve it
    s["a:fm"] = sample([3.5] * 3, [4.0] * 3, [4.5] * 3)
    assert compare("a > b", "--", "a:fm", "b:fm", s).verdict == HOLDS


def test_one_bad_training_seed_unresolves_a_claim_that_holds_over_test_seeds():
    # over test seeds a - b = 0.83 with little noise; but seed 2 lost 1.5 where seeds 0 and 1 gained 2
    a = sample([7.0, 7.1, 6.9], [7.0, 6.9, 7.1], [3.5, 3.6, 3.4])
    b = sample([5.0, 5.0, 5.0], [5.0, 5.0, 5.0], [5.0, 5.0, 5.0])
    c = compare("a > b", "--", "a:fm", "b:fm", {"a:fm": a, "b:fm": b})
    assert c.test_seed_diff_ci95[0] > 0.0  # the test-seed interval alone would say "holds"
    assert c.verdict == OPEN and c.diff == pytest.approx(2.5 / 3.0)
    mean, half = crossed(np.array(a["S_ep"]) - 5.0, lambda dof: stats.t.ppf(0.975, dof))
    assert c.diff_ci95 == pytest.approx((mean - half, mean + half), abs=1e-9)


def test_pooled_layouts_are_strata_weighted_equally():
    seeds = ["layout_0:1", "layout_0:2", "layout_1:1", "layout_1:2", "layout_1:3"]
    a = sample([6.0, 7.0, 2.0, 3.0, 2.5], [7.0, 8.0, 3.0, 4.0, 3.5], seeds=seeds)
    b = sample([5.0, 5.0, 1.0, 1.0, 1.0], seeds=seeds, budget=UNTRAINED)
    c = compare("a > b", "--", "a:fm", "b:fm", {"a:fm": a, "b:fm": b})
    assert c.rule == "paired, 2 training seeds x 5 test seeds on 2 layouts"
    d = np.array(a["S_ep"]) - np.array(b["S_ep"])
    d0, d1 = d[:, :2], d[:, 2:]
    assert c.diff == pytest.approx((d0.mean() + d1.mean()) / 2)  # not the pooled mean over 5 columns
    parts = [(x.mean(axis=ax).var(ddof=1) / n / 4, n - 1) for x in (d0, d1)
             for ax, n in ((1, x.shape[0]), (0, x.shape[1]))]
    var = sum(v for v, _ in parts)
    dof = var ** 2 / sum(v ** 2 / n for v, n in parts)
    half = stats.t.ppf(0.975, dof) * np.sqrt(var)
    assert c.diff_ci95 == pytest.approx((c.diff - half, c.diff + half), abs=1e-9) and c.verdict == HOLDS


def test_unequal_training_seed_counts_or_test_seeds_are_not_a_claim():
    s = {"a:fm": sample([3.0, 4.0, 5.0], [3.0, 4.0, 5.0], [3.0, 4.0, 5.0]),
         "b:fm": sample([1.0, 1.0, 1.0], [1.0, 1.0, 1.0])}
    c = compare("a > b", "--", "a:fm", "b:fm", s)
    assert c.verdict == UNEQUAL and "training seeds 3 vs 2: not paired" in c.ours
    s = {"a:fm": sample([10.0, 11.0, 12.0]), "b:fm": sample([1.0, 2.0, 3.0], seeds=[7, 8, 9])}
    c = compare("a > b", "--", "a:fm", "b:fm", s)
    assert c.verdict == UNEQUAL and "different seeds" in c.ours and c.diff_ci95 is None


def test_unequal_budgets_are_no_claim_and_an_untrained_baseline_needs_only_the_test_realizations():
    a, b = sample([6.0, 6.5, 7.0]), sample([1.0, 1.0, 1.0])
    assert compare("a > b", "--", "a:fm", "b:fm", {"a:fm": a, "b:fm": b}).equal_budgets is True
    for field, value in (("episodes", 30), ("episode_length", 100), ("realizations", 200),
                         ("learner_config", "ffff0000"), ("training_seeds", [5])):
        other = sample([1.0, 1.0, 1.0], budget={**a["budget"], field: value})
        c = compare("a > b", "--", "a:fm", "b:fm", {"a:fm": a, "b:fm": other})
        assert (c.verdict, c.magnitude, c.equal_budgets) == (UNEQUAL, UNEQUAL, False), field
        assert "; " in c.budgets  # both budgets spelled out
    baseline = sample([1.0, 1.0, 1.0], budget=UNTRAINED)
    c = compare("a > b", "--", "a:fm", "b:fm", {"a:fm": a, "b:fm": baseline})
    assert c.verdict == HOLDS and c.equal_budgets and "untrained" in c.budgets
    coarse = sample([1.0, 1.0, 1.0], budget={**UNTRAINED, "eval_realizations": 50})
    assert compare("a > b", "--", "a:fm", "b:fm", {"a:fm": a, "b:fm": coarse}).verdict == UNEQUAL


def test_policies_still_learning_make_the_row_not_converged():
    rising = [[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]]
    a, b = sample([6.0, 6.5, 7.0], curves=rising), sample([1.0, 1.0, 1.0])
    c = compare("a > b", "--", "a:fm", "b:fm", {"a:fm": a, "b:fm": b})
    assert (c.verdict, c.magnitude, c.converged) == (NOT_CONVERGED, NOT_CONVERGED, "no")
    short = sample([6.0, 6.5, 7.0], curves=[[5.0]])
    c = compare("a > b", "--", "a:fm", "b:fm", {"a:fm": short, "b:fm": b})
    assert c.verdict == HOLDS and c.converged == "not shown"


def test_magnitude_reads_the_paper_figure_against_our_interval():
    assert magnitude(39.62, (-1.0, 2.0)) == BELOW and magnitude(1.5, (1.2, 1.8)) == INSIDE
    assert magnitude(1.0, (1.2, 1.8)).startswith("our interval above") and magnitude(None, (0, 1)) == "no paper figure"
    assert magnitude(1.0, None) == "no interval"
    # an effect in the paper's direction but of a tenth of its size: the direction holds, the magnitude does not
    s = {"a:im": sample([10.0, 10.1, 9.9], [10.0, 10.2, 9.8], [10.1, 10.0, 9.9]),
         "a:fm": sample([9.5, 9.6, 9.4], [9.6, 9.7, 9.5], [9.5, 9.4, 9.6])}
    c = compare("a drops", "--", "a:im", "a:fm", s, kind="Delta_drop %", paper_value=39.62)
    assert c.verdict == HOLDS and c.magnitude == BELOW and 3.0 < c.value < 7.0
    assert c.value_ci95[0] < c.value < c.value_ci95[1] < 39.62


def test_one_test_seed_gives_no_interval_and_no_verdict():
    s = {"a:fm": sample([9.0], seeds=[1]), "b:fm": sample([1.0], seeds=[1])}
    c = compare("a > b", "--", "a:fm", "b:fm", s)
    assert c.verdict == OPEN and "no interval" in c.ours


PAPER = " [the paper's rewards]"
OURS = " [our loops' rewards]"


def test_cross_eval_claims_from_stored_samples():
    claims = by_claim(compute_claims({"cross_eval": cross_eval()}))
    for method in ("Human", "EUREKA", "LERE"):
        drop = claims[f"{method}-IM drops under FM tests (Delta_drop > 0){PAPER}"]
        assert drop.verdict == HOLDS and drop.diff == pytest.approx(2.5)
        assert drop.paper.endswith("%") and drop.quantity == "Delta_drop %" and drop.magnitude != "--"
        assert claims[f"{method}-FM beats {method}-IM under FM tests (Delta_gain > 0){PAPER}"].verdict == HOLDS
    lere_im = claims[f"LERE-IM drops under FM tests (Delta_drop > 0){PAPER}"]
    assert lere_im.value == pytest.approx(100 * 2.5 / 7) and "Delta_drop +35.7 %" in lere_im.ours
    assert lere_im.paper == "Delta_drop 39.62 %" and lere_im.paper_value == 39.62
    ordering = claims[f"LERE-FM > EUREKA-FM (FM tests){PAPER}"]
    assert ordering.paper == "6.58 vs 3.73 (a / b 1.76)" and ordering.value == pytest.approx(9.0 / 5.0)
    assert ordering.magnitude == "our interval above the paper's"        # 1.80 exactly, every seed
    assert claims[f"EUREKA-FM > Human-FM (FM tests){PAPER}"].verdict == HOLDS
    top = claims[f"LERE-FM has the highest FM-test S_ep{PAPER}"]
    assert top.verdict == HOLDS and top.paper == "6.58 vs 4.10 (its runner-up LERE-IM)"
    assert "every comparison holds; the closest" in top.ours
    assert claims["LERE-paper-FM beats K-means-PPA (FM tests, N = 6)"].verdict == HOLDS
    # our loops' rows are not in this output: they say what is missing, not an internal key
    ours = claims[f"LERE-FM > EUREKA-FM (FM tests){OURS}"]
    assert ours.verdict == MISSING and ours.ours == ("no results for LERE-ours-FM, EUREKA-ours-FM (experiment "
                                                     "cross_eval not in this report)")
    both = compute_claims({"cross_eval": cross_eval(families={"Human": "Human", "EUREKA": "EUREKA-ours",
                                                              "LERE": "LERE-ours"})})
    assert by_claim(both)[f"LERE-FM > EUREKA-FM (FM tests){OURS}"].verdict == HOLDS


def test_highest_fm_claim_flips_when_one_competitor_overtakes():
    # at 4.5 LERE-FM sits below EUREKA-FM's 5.0 on every test seed (and below K-means-PPA's 6.0)
    claims = by_claim(compute_claims({"cross_eval": cross_eval(lere_fm=(4.5, 4.5, 4.5))}))
    top = claims[f"LERE-FM has the highest FM-test S_ep{PAPER}"]
    assert top.verdict == FAILS and top.ours.startswith("vs EUREKA-paper-FM (the first comparison that does not hold)")
    assert claims["LERE-paper-FM beats K-means-PPA (FM tests, N = 6)"].verdict == FAILS
    # one noisy competitor: no longer resolved
    claims = by_claim(compute_claims({"cross_eval": cross_eval(lere_fm=(4.0, 6.0, 8.0))}))
    assert claims[f"LERE-FM has the highest FM-test S_ep{PAPER}"].verdict == OPEN


def test_ablation_and_efficiency_claims():
    ablation = ExperimentOutput(key="ablation", title="abl", samples={
        "LERE-paper-FM:fm": sample([5.0, 5.0, 5.0]), "Only Global-FM:fm": sample([1.0, 1.5, 2.0]),
        "Only Local-FM:fm": sample([6.0, 6.0, 6.0]), "LERE-ours-FM:fm": sample([5.0, 5.2, 5.4]),
        "w/o Macro-FM:fm": sample([4.0, 4.5, 5.0], budget={**BUDGET, "episodes": 15, "training_seeds": [0]})})
    columns = ["method", "LLM queries", "queries paper", "candidates generated", "tokens", "tokens paper"]
    efficiency = ExperimentOutput(key="efficiency", title="eff", tables=[Table(
        name="efficiency", caption="", columns=columns,
        rows=[["LERE", 8, 12, 8, 9_000, 184_617], ["EUREKA", 4, 96, 4, 5_000, 2_269_374]])])
    claims = by_claim(compute_claims({"ablation": ablation, "efficiency": efficiency}))
    structure = " [the paper's R_opt and its parts]"
    loop = " [our loop and its variants, each best reward retrained]"
    assert claims[f"Full LERE beats Only Global{structure}"].verdict == HOLDS
    assert claims[f"Full LERE beats Only Local{structure}"].verdict == FAILS
    assert claims[f"Full LERE beats w/o Macro{loop}"].verdict == UNEQUAL  # trained on another budget: no claim
    assert claims[f"Full LERE beats w/o Micro{loop}"].verdict == MISSING  # no candidate of that run trained
    queries = claims["LERE needs fewer LLM queries than EUREKA"]
    assert (queries.verdict, queries.ours, queries.paper) == (FAILS, "8 vs 4 (ratio 2.000)", "12 vs 96 (ratio 0.125)")
    assert queries.magnitude == "our ratio above the paper's"
    efficiency.tables[0].rows[0][1] = 2
    efficiency.tables[0].rows[0][4] = 1_000
    claims = by_claim(compute_claims({"efficiency": efficiency}))
    assert claims["LERE needs fewer LLM queries than EUREKA"].verdict == HOLDS
    assert claims["LERE needs fewer LLM tokens than EUREKA"].verdict == HOLDS
    for row in efficiency.tables[0].rows:  # the offline designer: nothing was queried
        row[1] = row[4] = 0
    assert by_claim(compute_claims({"efficiency": efficiency}))["LERE needs fewer LLM tokens than EUREKA"].verdict \
        == MISSING
    # experiments not in the report: every row says so rather than guessing
    assert {c.verdict for c in compute_claims({})} == {MISSING}


def test_claims_come_from_the_stored_results_and_reach_report_and_summary(tmp_path):
    path = tmp_path / "experiments" / "cross_eval.json"
    output = cross_eval()
    output.tables.append(Table(name="cross_eval", caption="cross table", columns=["policy"], rows=[["x"]]))
    output.save(path)
    stored = ExperimentOutput.load(path)
    claims = compute_claims({"cross_eval": stored})
    header = {"title": "t", "label": "L", "preset": "smoke", "seed": 0, "designer": "offline", "started": "now",
              "total_wall_time_s": 1.0, "environment": {"python": "3"}, "config_toml": "a = 1\n"}
    write_report(tmp_path, [stored], header, ["d"], claims)
    md = (tmp_path / "report.md").read_text()
    assert md.index("## Claims of the paper") < md.index("## Discussion")
    row = next(line for line in md.splitlines() if line.startswith(f"| LERE-FM > EUREKA-FM (FM tests){PAPER}"))
    assert "| 9.00 vs 5.00; diff +4.00 [+4.00, +4.00]; a / b 1.80 [1.80, 1.80] |" in row
    assert row.endswith("| paired, 1 training seed x 3 test seeds | yes | holds | our interval above the paper's |")
    html = (tmp_path / "report.html").read_text()
    claims_html = html[html.index("<h2>Claims of the paper</h2>"):html.index("<h2>Discussion")]
    assert "<th>direction</th>" in claims_html and "<th>magnitude</th>" in claims_html
    assert f"<td>LERE-FM &gt; EUREKA-FM (FM tests){PAPER.replace(chr(39), '&#x27;')}</td>" in claims_html
    assert "cross table" not in claims_html
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["claims"] == [c.to_json() for c in claims] and "config_toml" not in summary
    first = next(c for c in summary["claims"] if c["claim"].startswith("LERE-FM > EUREKA-FM"))
    assert first["verdict"] == HOLDS and first["magnitude"] == "our interval above the paper's"
    assert first["value_ci95"] == pytest.approx([1.8, 1.8]) and first["equal_budgets"] is True
    assert summary["experiments"]["cross_eval"]["title"] == "cross"
    # the stored numbers change: the verdict in the rewritten report follows
    stored.samples["LERE-paper-FM:fm"] = sample([1.0, 1.0, 1.0])
    write_report(tmp_path, [stored], header, ["d"], compute_claims({"cross_eval": stored}))
    md = (tmp_path / "report.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith(f"| LERE-FM > EUREKA-FM (FM tests){PAPER}"))
    assert "| does not hold |" in row


def test_flight_trend_counts_come_from_the_trend_rows_only():
    table = Table(name="flight_trends", caption="", columns=["trend (paper)", "paper", "ours-paper", "ours-px4"],
                  rows=[["t1", "yes", "no (68%)", "yes (100%)"], ["t2", "yes", "yes (90%)", "no (50%)"],
                        ["t3", "yes", "no (10%)", "yes (85%)"],
                        ["trends shown (of the rows above)", "3", "1", "2"],
                        ["trends shown with |dz| <= 15 m only", "3", "1", "2"]])
    assert flight_trend_counts(table) == {"ours-paper": (1, 3), "ours-px4": (2, 3)}


def test_weak_policies_are_those_below_random_and_hover():
    table = Table(name="oracle", caption="", columns=["policy", "S_ep"],
                  rows=[["Human-FM", 1.5], ["LERE-paper-FM", 3.0], ["Random", 1.8], ["Hover", 2.2]])
    assert weak_policies(table) == (["Human-FM"], 2.2)
    assert weak_policies(Table(name="oracle", caption="", columns=["policy", "S_ep"], rows=[["x-FM", 1.0]])) is None
    verdict = below_baselines_verdict({"oracle": ExperimentOutput(key="oracle", title="oracle", tables=[table])})
    assert verdict.startswith("At this budget the MADDPG policies ['Human-FM'] score below the random/hover "
                              "baselines (2.20 bit/s/Hz)")
    assert below_baselines_verdict({}) is None


def test_malformed_sample_names_the_sample():
    s = {"a:fm": {"test_seeds": [1], "S_ep": []}, "b:fm": sample([1.0], seeds=[1])}
    with pytest.raises(ValueError, match=r"samples\['a:fm'\]\['S_ep'\]"):
        compare("a > b", "--", "a:fm", "b:fm", s)
    s["a:fm"] = {"test_seeds": [1, 2], "S_ep": [[1.0]]}
    with pytest.raises(ValueError, match=r"samples\['a:fm'\]: 2 test_seeds but 1 S_ep"):
        compare("a > b", "--", "a:fm", "b:fm", s)
