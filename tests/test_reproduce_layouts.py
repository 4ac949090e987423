"""The paper's reading in the reproduction: one pass per fixed user layout, pooled in the report, plus Table
cross_eval with a new layout every episode (docs/design.md "Reproduction")."""

from __future__ import annotations

import numpy as np
import pytest

from lere.config import load_config
from lere.experiments import reproduce
from lere.experiments.claims import compare
from lere.experiments.core import ExperimentOutput, Table
from lere.experiments.layouts import pool


def _output(s_ep_a, s_ep_b, value, text="same", count=3):
    table = Table(name="t", caption="c", columns=["policy", "S", "n", "note"], rows=[["A", value, count, text]])
    return ExperimentOutput(key="x", title="X", tables=[table], figures=[("fig", "figures/f.png")], wall_time_s=2.0,
                            samples={"A:fm": {"test_seeds": [1, 2, 3], "S_ep": s_ep_a},
                                     "B:fm": {"test_seeds": [1, 2, 3], "S_ep": s_ep_b}})


def test_pool_averages_cells_and_keeps_the_pairing_per_layout_and_test_seed():
    l0 = _output([[1.0, 2.0, 3.0], [3.0, 4.0, 5.0]], [[0.0, 1.0, 1.0], [1.0, 1.0, 2.0]], 2.0)
    l1 = _output([[5.0, 5.0, 6.0], [7.0, 7.0, 6.0]], [[4.0, 6.0, 5.0], [6.0, 6.0, 5.0]], 4.0, text="other")
    pooled = pool({"layout_0": l0, "layout_1": l1})
    row = pooled.tables[0].rows[0]
    assert row[1] == pytest.approx(3.0) and row[2] == 3 and isinstance(row[2], int)
    assert row[3] == "layout_0: same / layout_1: other"
    assert pooled.figures[0][1] == "layout_0/figures/f.png" and pooled.wall_time_s == 4.0
    a = pooled.samples["A:fm"]
    assert a["test_seeds"] == ["layout_0:1", "layout_0:2", "layout_0:3", "layout_1:1", "layout_1:2", "layout_1:3"]
    assert a["S_ep"] == [[1.0, 2.0, 3.0, 5.0, 5.0, 6.0], [3.0, 4.0, 5.0, 7.0, 7.0, 6.0]]
    # the pooled claim pairs per layout, training seed and test seed, each layout one stratum
    claim = compare("A > B", "", "A:fm", "B:fm", pooled.samples)
    assert claim.rule == "paired, 2 training seeds x 6 test seeds on 2 layouts"
    d0 = np.array([[1, 2, 3], [3, 4, 5]]) - np.array([[0, 1, 1], [1, 1, 2]])
    d1 = np.array([[5, 5, 6], [7, 7, 6]]) - np.array([[4, 6, 5], [6, 6, 5]])
    assert claim.diff == pytest.approx((d0.mean() + d1.mean()) / 2)
    # and keeps the narrower interval over the six (layout, test seed) cells, training-seed means A - B
    d = np.array([2, 3, 4, 6, 6, 6]) - np.array([0.5, 1, 1.5, 5, 6, 5])
    assert claim.test_seed_diff_ci95[1] == pytest.approx(d.mean() + 2.570582 * d.std(ddof=1) / np.sqrt(6), abs=1e-5)


def test_pool_refuses_outputs_of_different_shape():
    l0 = _output([[1.0, 2.0, 3.0]], [[0.0, 1.0, 1.0]], 2.0)
    l1 = _output([[1.0, 2.0, 3.0]], [[0.0, 1.0, 1.0]], 2.0)
    l1.tables[0].rows.append(["B", 1.0, 3, "same"])
    with pytest.raises(ValueError, match="layout_1"):
        pool({"layout_0": l0, "layout_1": l1})
    l2 = _output([[1.0, 2.0, 3.0]], [[0.0, 1.0, 1.0]], 2.0)
    l2.samples["A:fm"]["S_ep"] = [[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]
    with pytest.raises(ValueError, match="training seeds"):
        pool({"layout_0": l0, "layout_2": l2})
    with pytest.raises(ValueError, match="at least one"):
        pool({})


@pytest.fixture
def without_evolution(monkeypatch):
    """Table cross_eval without our loops' rows: these tests are about the layouts, not the evolution runs
    (tests/test_reproduce_smoke.py runs those)."""
    from lere.experiments import cross_eval

    monkeypatch.setattr(cross_eval, "evolved_rewards", lambda ctx, variants: {})


def test_reproduce_runs_each_layout_pools_them_and_adds_the_episode_reading(tmp_path, without_evolution):
    out = tmp_path / "r"
    outputs = reproduce(preset="smoke", out=out, only=["cross_eval"], layout_seeds=[3, 5], progress=False)
    per_layout = {s: ExperimentOutput.load(out / f"layout_{s}" / "experiments" / "cross_eval.json") for s in (3, 5)}
    for s in (3, 5):
        assert (out / f"layout_{s}" / "report.md").is_file()
        for run in (out / f"layout_{s}" / "runs").glob("*/train"):
            scenario = load_config(run / "config.toml").scenario
            assert (scenario.ue_layout, scenario.layout_seed) == ("fixed", s)
    # the layouts differ (K-means-PPA is deterministic given the layout, so its S_ep tells them apart)
    km = {s: per_layout[s].samples["K-means-PPA:fm"]["S_ep"] for s in (3, 5)}
    assert km[3] != km[5]
    pooled = outputs["cross_eval"]
    s_fm = pooled.tables[0].columns.index("S_FM")
    for r, row in enumerate(pooled.tables[0].rows):
        assert row[s_fm] == pytest.approx(np.mean([per_layout[s].tables[0].rows[r][s_fm] for s in (3, 5)]))
    assert pooled.samples["K-means-PPA:fm"]["S_ep"] == [km[3][0] + km[5][0]]
    stored = ExperimentOutput.load(out / "experiments" / "cross_eval.json")
    assert stored.samples == pooled.samples
    # beyond the paper: a new layout every episode, in its own folder and section
    runs = list((out / "episode" / "runs").glob("*/train"))
    assert runs and all(load_config(run / "config.toml").scenario.ue_layout == "episode" for run in runs)
    assert "cross_eval_episode" in outputs
    md = (out / "report.md").read_text()
    assert "Beyond the paper" in md and "2 fixed layout(s) (layout_3, layout_5)" in md
    assert "with a new user layout every episode (beyond the paper)" in md
    # a rerun loads everything and rewrites no experiment file
    before = {p: p.stat().st_mtime_ns for p in out.glob("**/experiments/*.json")}
    reproduce(preset="smoke", out=out, only=["cross_eval"], layout_seeds=[3, 5], progress=False)
    assert {p: p.stat().st_mtime_ns for p in out.glob("**/experiments/*.json")} == before
    with pytest.raises(FileExistsError, match="layouts"):
        reproduce(preset="smoke", out=out, only=["cross_eval"], layout_seeds=[3], progress=False)
    with pytest.raises(ValueError, match="layout_seeds"):
        reproduce(preset="smoke", out=tmp_path / "bad", layout_seeds=[1, 1], progress=False)
    with pytest.raises(ValueError, match="ue_layout"):
        reproduce(preset="smoke", out=tmp_path / "bad", ue_layout="sometimes", progress=False)


def test_cli_episode_reading_runs_that_reading_alone(tmp_path, without_evolution):
    from lere.cli import main

    out = tmp_path / "e"
    assert main(["reproduce", "--preset", "smoke", "--only", "cross_eval", "--ue-layout", "episode", "--out",
                 str(out), "--no-progress"]) == 0
    assert (out / "episode" / "experiments" / "cross_eval.json").is_file()
    assert not list(out.glob("layout_*")) and not (out / "experiments" / "cross_eval_episode.json").exists()
    md = (out / "report.md").read_text()
    assert "a new layout every training and test episode" in md and "Beyond the paper" not in md
    assert main(["reproduce", "--preset", "smoke", "--only", "cross_eval", "--layout-seeds", "-1", "--out",
                 str(tmp_path / "neg"), "--no-progress"]) == 2


def test_a_budget_of_ones_own_resumes_under_another_worker_count_and_refuses_another_budget(tmp_path):
    import dataclasses

    from lere.experiments.presets import get_preset
    from lere.io import FolderInUse

    own = dataclasses.replace(get_preset("smoke"), name="mine")
    reproduce(own, out=tmp_path, only=["flight_errors"], progress=False, workers=1)
    stored = (tmp_path / "experiments" / "flight_errors.json").stat().st_mtime_ns
    # no result depends on the worker count, so it is no other reproduction: the finished experiment is loaded
    reproduce(own, out=tmp_path, only=["flight_errors"], progress=False, workers=2)
    assert (tmp_path / "experiments" / "flight_errors.json").stat().st_mtime_ns == stored
    with pytest.raises(FolderInUse, match="another preset"):
        reproduce(dataclasses.replace(own, eval_episodes=own.eval_episodes + 1), out=tmp_path, only=["flight_errors"],
                  progress=False)
