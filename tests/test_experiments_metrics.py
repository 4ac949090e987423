"""Metric definitions of Section VIII against hand-computed values, and the report plumbing."""

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from lere.experiments import paper_values
from lere.experiments.core import ExperimentOutput, Table
from lere.experiments.metrics import (crossed_interval, delta_drop, delta_drop_interval, delta_gain,
                                     delta_gain_interval, levelled_off, mean_ci95, per_ep, ratio_interval, s_ep)
from lere.experiments.presets import PRESETS, get_preset
from lere.experiments.report import column_decimals, format_cell, write_report
from lere.marl.evaluation import t_interval


def test_deltas_reproduce_the_papers_own_table():
    # Table cross_eval: Delta_drop and Delta_gain follow from the S columns of the same table.
    t = paper_values.CROSS_EVAL
    for method in ("Human", "EUREKA", "LERE"):
        im, fm = t[f"{method}-IM"], t[f"{method}-FM"]
        assert delta_drop(im["S_IM"], im["S_FM"]) == pytest.approx(im["drop"], abs=0.01)
        assert delta_gain(fm["S_FM"], im["S_FM"]) == pytest.approx(fm["gain"], abs=0.01)


def test_delta_hand_values_and_bad_input():
    assert delta_drop(4.0, 3.0) == pytest.approx(25.0)
    assert delta_gain(3.0, 2.0) == pytest.approx(50.0)
    assert delta_gain(2.0, 2.0) == 0.0
    with pytest.raises(ValueError, match="s_im_im"):
        delta_drop(0.0, 1.0)
    with pytest.raises(ValueError, match="s_im_fm"):
        delta_gain(1.0, float("nan"))


def test_s_ep_and_per_ep_hand_values():
    se = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    assert s_ep(se, window=5) == pytest.approx((3 + 4 + 5 + 6 + 7) / 5)
    assert s_ep(se, window=10) == pytest.approx(4.0)
    per = np.array([[0.0, 0.2], [0.4, 0.6]])
    assert per_ep(per) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="se_mean_per_slot"):
        s_ep([], 5)
    with pytest.raises(ValueError, match="per"):
        per_ep(np.zeros(3))


def test_mean_ci95_matches_t_interval():
    x = [1.0, 2.0, 3.0, 4.0]
    mean, half = mean_ci95(x)
    assert mean == 2.5
    # t_{0.975, 3} = 3.18245; s = 1.29099; half = t s / 2
    assert half == pytest.approx(3.182446 * 1.290994 / 2, rel=1e-5)
    assert mean_ci95([5.0]) == (5.0, 0.0)


def test_presets_and_unknown_name():
    assert {"smoke", "quick", "standard", "paper"} <= set(PRESETS)
    assert get_preset("paper").episode_length == 100
    with pytest.raises(ValueError, match="valid presets"):
        get_preset("huge")


@pytest.mark.parametrize("name", ["standard", "paper"])
def test_claim_presets_carry_the_statistics_the_claims_need(name):
    # The minimum for a claims table: 3 fixed layouts, 3 training seeds per cross_eval / ablation row,
    # 20 test episodes, and the paper's N = 6 / (M, K) = (4, 10) setting inside the sweeps.
    p = get_preset(name)
    assert len(p.layout_seeds) >= 3 and len(p.seeds) >= 3 and p.eval_episodes >= 20
    assert 6 in p.antennas and (4, 10) in p.scales
    assert p.eval_realizations >= p.realizations


def test_report_renders_tables_figures_and_round_trips(tmp_path):
    import matplotlib.pyplot as plt

    (tmp_path / "figures").mkdir()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    fig.savefig(tmp_path / "figures" / "a.png")
    plt.close(fig)
    table = Table(name="t", caption="cap", columns=["a", "b"], rows=[["x", 1.23456], ["y", None]])
    exp = ExperimentOutput(key="k", title="Title", tables=[table], figures=[("fig a", "figures/a.png")],
                           notes=["n1"], wall_time_s=1.5)
    exp.save(tmp_path / "k.json")
    assert ExperimentOutput.load(tmp_path / "k.json") == exp
    header = {"title": "T", "label": "SMOKE", "preset": "smoke", "seed": 0, "designer": "offline", "started": "now",
              "total_wall_time_s": 1.5, "environment": {"python": "3.11"}, "config_toml": "[a]\nb = 1\n"}
    md, html = write_report(tmp_path, [exp], header, ["one difference"])
    text = md.read_text()
    assert "| x | 1.23 |" in text and "| y | -- |" in text and "![fig a](figures/a.png)" in text
    page = html.read_text()
    assert "data:image/png;base64," in page and "one difference" in page
    assert table.finite_cells() and not Table("t", "c", ["a"], [[math.nan]]).finite_cells()


def test_format_cell_and_one_format_per_column():
    assert format_cell(3) == "3" and format_cell(2.0) == "2.00" and format_cell(184617.0) == "184617"
    assert format_cell(0.004, 3) == "0.004" and format_cell(None) == "--" and format_cell("a") == "a"
    # a column holding 0.29 and 0.00334 shows both with the decimals the smaller needs (2 significant digits)
    assert column_decimals([0.29, 0.00334, "--", 5]) == 4 and column_decimals([0.29, 1.5]) == 2
    assert column_decimals([0.05, 0.0]) == 3 and column_decimals([1e-9]) == 4
    table = Table(name="t", caption="c", columns=["PER"], rows=[[0.29], [0.00334]])
    md, _ = write_report(Path(tempfile.mkdtemp()), [ExperimentOutput(key="k", title="T", tables=[table])],
                         {"title": "T", "label": "L", "preset": "smoke", "seed": 0, "designer": "offline",
                          "started": "now", "total_wall_time_s": 0.0, "environment": {}, "config_toml": ""}, [])
    assert "| 0.2900 |" in md.read_text() and "| 0.0033 |" in md.read_text()


def _coverage(interval, sigma_seed, sigma_test, reps=1500, seeds=3, tests=20, strata=3, seed=0):
    """Share of intervals covering the true mean 0 of d = seed effect + test effect + noise."""
    rng = np.random.default_rng(seed)
    hits = 0
    for _ in range(reps):
        data = [rng.normal(0, sigma_seed, (seeds, 1)) + rng.normal(0, sigma_test, (1, tests))
                + rng.normal(0, 0.3, (seeds, tests)) for _ in range(strata)]
        lo, hi = interval(data)
        hits += lo <= 0.0 <= hi
    return hits / reps


def _test_seeds_alone(data):
    lo, hi = t_interval(np.concatenate([d.mean(axis=0) for d in data]))
    return lo, hi


@pytest.mark.parametrize("sigma_seed, sigma_test", [(1.0, 0.2), (0.2, 1.0), (0.5, 0.5)])
def test_crossed_interval_covers_the_mean_whichever_seeds_vary(sigma_seed, sigma_test):
    coverage = _coverage(lambda data: crossed_interval(data)[1], sigma_seed, sigma_test)
    assert 0.93 <= coverage <= 0.995  # conservative (the interaction counted twice), never far below 95 %


def test_test_seed_interval_alone_misses_the_training_seed_spread():
    # the second method the crossed interval replaces: with a large training-seed spread it under-covers badly
    assert _coverage(_test_seeds_alone, 1.0, 0.2) < 0.6


def test_crossed_interval_edge_cases_and_bad_input():
    mean, ci = crossed_interval([np.array([[2.0]])])
    assert mean == 2.0 and ci is None                      # one seed, one test: nothing to estimate
    assert crossed_interval([np.full((3, 4), 1.5)]) == (1.5, (1.5, 1.5))
    with pytest.raises(ValueError, match=r"strata\[0\]"):
        crossed_interval([np.array([1.0, 2.0])])
    with pytest.raises(ValueError, match="at least one"):
        crossed_interval([])
    with pytest.raises(ValueError, match="level"):
        crossed_interval([np.ones((2, 2))], level=1.0)


def _ratio_coverage(sigma_seed, sigma_test, reps=1500, seeds=3, tests=20, strata=3, seed=1):
    """Share of delta-method intervals covering the true ratio 0.8 of b-scaled cells with seed and test effects."""
    rng = np.random.default_rng(seed)
    hits = 0
    for _ in range(reps):
        num, den = [], []
        for _ in range(strata):
            base = 5.0 + rng.normal(0, sigma_test, (1, tests))               # shared by both sides of a cell
            b = base + rng.normal(0, sigma_seed, (seeds, 1)) + rng.normal(0, 0.2, (seeds, tests))
            a = 0.8 * base + rng.normal(0, sigma_seed, (seeds, 1)) + rng.normal(0, 0.2, (seeds, tests))
            num.append(a)
            den.append(b)
        _, (lo, hi) = ratio_interval(num, den)
        hits += lo <= 0.8 <= hi
    return hits / reps


@pytest.mark.parametrize("sigma_seed, sigma_test", [(0.5, 0.1), (0.1, 0.5), (0.3, 0.3)])
def test_ratio_interval_covers_the_true_ratio_whichever_seeds_vary(sigma_seed, sigma_test):
    assert 0.93 <= _ratio_coverage(sigma_seed, sigma_test) <= 0.995


def test_ratio_interval_is_the_ratio_of_stratum_means_and_the_deltas_follow():
    num = [np.array([[4.0, 5.0], [5.0, 6.0]]), np.array([[2.0, 2.0, 2.0]])]
    den = [np.array([[5.0, 5.0], [5.0, 5.0]]), np.array([[4.0, 4.0, 4.0]])]
    ratio, ci = ratio_interval(num, den)
    assert ratio == pytest.approx(((5.0 + 2.0) / 2) / ((5.0 + 4.0) / 2)) and ci[0] < ratio < ci[1]
    drop, drop_ci = delta_drop_interval(den, num)     # S_IM = den, S_FM = num: 100 (1 - ratio)
    assert drop == pytest.approx(100 * (1 - ratio)) and drop_ci == pytest.approx((100 * (1 - ci[1]), 100 * (1 - ci[0])))
    gain, gain_ci = delta_gain_interval(num, den)
    assert gain == pytest.approx(100 * (ratio - 1)) and gain_ci == pytest.approx((100 * (ci[0] - 1), 100 * (ci[1] - 1)))
    exact, exact_ci = ratio_interval([np.full((2, 3), 3.0)], [np.full((2, 3), 6.0)])
    assert exact == 0.5 and exact_ci == (0.5, 0.5)
    with pytest.raises(ValueError, match="cell for cell"):
        ratio_interval([np.ones((2, 2))], [np.ones((2, 3))])
    with pytest.raises(ValueError, match="denominator"):
        ratio_interval([np.ones((2, 2))], [np.zeros((2, 2))])
    with pytest.raises(ValueError, match="same number"):
        ratio_interval([np.ones((2, 2))], [])


def test_levelled_off_reads_the_last_quarter_against_the_one_before():
    flat = [[3.0, 4.0, 5.0, 5.1, 5.0, 5.05, 5.0, 5.02]] * 3
    assert levelled_off(flat)["levelled"] is True
    rising = [[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0], [1.0, 2.1, 3.0, 4.2, 5.0, 6.1, 7.0, 8.1]]
    out = levelled_off(rising)
    # quarters of 8 points: the last two against the two before, per run, then averaged over runs
    expected = np.mean([100 * (7.5 - 5.5) / 5.5, 100 * (7.55 - 5.55) / 5.55])
    assert out["levelled"] is False and out["rise_pct"] == pytest.approx(expected)
    noisy = [[5.0, 5.0, 5.0, 5.0, 4.0, 4.0, 4.0, 6.0], [5.0, 5.0, 5.0, 5.0, 6.0, 6.0, 6.0, 4.0]]
    assert levelled_off(noisy)["levelled"] is False      # too noisy to rule out a rise: not shown to level off
    assert levelled_off([[5.0]])["levelled"] is None and levelled_off([[4.0, 5.0, 5.0]])["levelled"] is None
    with pytest.raises(ValueError, match="curves"):
        levelled_off([[1.0, float("nan")]])
