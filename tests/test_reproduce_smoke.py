"""End to end: the smoke preset of ``lere reproduce`` writes every artefact with finite table cells,
and a rerun on the same folder loads the finished experiments instead of repeating them."""

import json

import pytest

from lere.cli import main
from lere.experiments import EXPERIMENTS
from lere.experiments.core import ExperimentOutput


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--preset", "smoke", "--out", str(out), "--no-progress"]) == 0
    return out


def test_every_experiment_has_tables_figures_and_finite_cells(smoke_run):
    for key in EXPERIMENTS:
        exp = ExperimentOutput.load(smoke_run / "experiments" / f"{key}.json")
        assert exp.tables, key
        for table in exp.tables:
            assert table.rows, (key, table.name)
            assert table.finite_cells(), (key, table.name)
            assert all(len(row) == len(table.columns) for row in table.rows), (key, table.name)
        for _, rel in exp.figures:
            assert (smoke_run / rel).stat().st_size > 1000, rel
    expected_figures = {"train_se.png", "train_per.png", "test_matched.png", "test_mismatched.png",
                        "traj_lere_fm.png", "traj_lere_im.png", "reward_transfer.png"}
    assert expected_figures <= {p.name for p in (smoke_run / "figures").glob("*.png")}


def test_report_sets_paper_values_beside_ours(smoke_run):
    md = (smoke_run / "report.md").read_text()
    assert "SMOKE-PRESET RESULT" in md
    assert "S_FM paper" in md and "6.58" in md  # LERE-FM's S_FM in the paper's Table cross_eval
    assert "Delta_drop" in md and "not an LLM" in md
    html = (smoke_run / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 7


def test_rerun_resumes_from_finished_experiments(smoke_run):
    stamp = json.loads((smoke_run / "reproduce.json").read_text())
    assert stamp["preset"] == "smoke"
    before = {p.name: p.stat().st_mtime_ns for p in (smoke_run / "experiments").glob("*.json")}
    assert main(["reproduce", "--preset", "smoke", "--out", str(smoke_run), "--no-progress",
                 "--only", "cross_eval", "oracle"]) == 0
    after = {p.name: p.stat().st_mtime_ns for p in (smoke_run / "experiments").glob("*.json")}
    assert after == before
    # another preset in the same folder is refused, not mixed in
    assert main(["reproduce", "--preset", "quick", "--out", str(smoke_run), "--no-progress"]) == 2
