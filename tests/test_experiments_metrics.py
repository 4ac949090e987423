"""Metric definitions of Section VIII against hand-computed values, and the report plumbing."""

import math

import numpy as np
import pytest

from lere.experiments import paper_values
from lere.experiments.core import ExperimentOutput, Table
from lere.experiments.metrics import delta_drop, delta_gain, mean_ci95, per_ep, s_ep
from lere.experiments.presets import PRESETS, get_preset
from lere.experiments.report import format_cell, write_report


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


def test_format_cell():
    assert format_cell(3) == "3" and format_cell(2.0) == "2.00" and format_cell(184617.0) == "184617"
    assert format_cell(0.004) == "0.004" and format_cell(None) == "--" and format_cell("a") == "a"
