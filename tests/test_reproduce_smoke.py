"""End to end: the smoke preset of ``lere reproduce`` writes every artefact with finite table cells,
and a rerun on the same folder loads the finished experiments instead of repeating them."""

import json

import pytest

from lere.cli import main
from lere.experiments import EXPERIMENTS
from lere.experiments.core import ExperimentOutput
from lere.experiments.reproduce import OPT_IN


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--preset", "smoke", "--out", str(out), "--no-progress"]) == 0
    return out


def test_every_experiment_has_tables_figures_and_finite_cells(smoke_run):
    assert not (smoke_run / "experiments" / "imfm.json").exists()   # opt-in: only with --only imfm
    for key in (k for k in EXPERIMENTS if k not in OPT_IN):
        exp = ExperimentOutput.load(smoke_run / "experiments" / f"{key}.json")
        assert exp.tables, key
        for table in exp.tables:
            assert table.rows, (key, table.name)
            assert table.finite_cells(), (key, table.name)
            assert all(len(row) == len(table.columns) for row in table.rows), (key, table.name)
        for _, rel in exp.figures:
            assert (smoke_run / rel).stat().st_size > 1000, rel
    expected_figures = {"train_se.png", "train_per.png", "test_matched.png", "test_mismatched.png",
                        "traj_lere_paper_fm.png", "traj_lere_paper_im.png", "reward_transfer.png"}
    assert expected_figures <= {p.name for p in (smoke_run / "layout_0" / "figures").glob("*.png")}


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


def test_claims_table_opens_the_report_and_matches_the_stored_samples(smoke_run):
    from lere.experiments.claims import FAILS, HOLDS, MISSING, NOT_CONVERGED, OPEN

    md = (smoke_run / "report.md").read_text()
    assert md.index("## Claims of the paper") < md.index("## Discussion")
    summary = json.loads((smoke_run / "summary.json").read_text())
    claims = {c["claim"]: c for c in summary["claims"]}
    # per reading (the paper's rewards, our loops'): highest, 3 drops, 3 gains, 2 orderings; 5 ablations, 2 counts,
    # 2 against K-means-PPA and the one beyond the paper
    assert len(claims) == len(summary["claims"]) == 2 * 9 + 5 + 2 + 2 + 1
    assert {c["verdict"] for c in claims.values()} <= {HOLDS, FAILS, OPEN, MISSING, NOT_CONVERGED}
    for claim in claims.values():
        assert (f"| {claim['claim']} | {claim['paper']} | {claim['ours']} | {claim['budgets']} | {claim['rule']} | "
                f"{claim['converged']} | {claim['verdict']} | {claim['magnitude']} |") in md
        # no row compares policies trained on unequal budgets, and every compared row has a magnitude reading
        assert claim["equal_budgets"] is not False, claim["claim"]
        if claim["verdict"] != MISSING:
            assert claim["magnitude"] not in ("", "--"), claim["claim"]
    # the offline designer queries no LLM: the efficiency rows say so instead of a verdict
    assert claims["LERE needs fewer LLM queries than EUREKA"]["verdict"] == MISSING
    # the stored per-seed samples are the numbers of the cross_eval table, for the paper's rewards and our loops'
    cross = ExperimentOutput.load(smoke_run / "experiments" / "cross_eval.json")
    rows = {row[0]: row for row in cross.tables[0].rows}
    assert {"LERE-ours-FM", "EUREKA-ours-IM", "LERE-paper-FM", "Human-IM"} <= set(rows)
    s_fm = cross.tables[0].columns.index("S_FM")
    for policy, row in rows.items():
        values = [x for seed in cross.samples[f"{policy}:fm"]["S_ep"] for x in seed]
        assert sum(values) / len(values) == pytest.approx(row[s_fm], rel=1e-12)
    lere = claims["LERE-FM > EUREKA-FM (FM tests) [the paper's rewards]"]
    assert lere["diff"] == pytest.approx(rows["LERE-paper-FM"][s_fm] - rows["EUREKA-paper-FM"][s_fm], abs=1e-12)
    ours = claims["LERE-FM > EUREKA-FM (FM tests) [our loops' rewards]"]
    assert ours["diff"] == pytest.approx(rows["LERE-ours-FM"][s_fm] - rows["EUREKA-ours-FM"][s_fm], abs=1e-12)


def test_discussion_counts_come_from_the_tables(smoke_run):
    from lere.experiments.claims import flight_trend_counts

    md = (smoke_run / "report.md").read_text()
    flight = ExperimentOutput.load(smoke_run / "experiments" / "flight_errors.json")
    trends = next(t for t in flight.tables if t.name == "flight_trends")
    summary_row = next(row for row in trends.rows if row[0].startswith("trends shown (of the rows above)"))
    counts = flight_trend_counts(trends)
    assert [str(n) for n, _ in counts.values()] == summary_row[2:]           # the table's own count row
    sentence = ", ".join(f"{n} of {total} with the {col.removeprefix('ours-')} profile"
                         for col, (n, total) in counts.items())
    assert f"our model shows {sentence}" in md


def test_reproduce_with_an_llm_designer_counts_its_requests(tmp_path, monkeypatch):
    """--designer/--model/--base-url reach the evolution runs; the efficiency table is the server's own count."""
    from test_evolution_designer import GOOD_REPLY, ChatServer

    monkeypatch.delenv("OPENAI_API_KEY", raising=False)  # a local server needs no key
    out = tmp_path / "llm"
    with ChatServer([]) as server:
        assert main(["reproduce", "--preset", "smoke", "--only", "efficiency", "--designer", "openai", "--model",
                     "local-model", "--base-url", server.url, "--out", str(out), "--no-progress"]) == 0
    assert server.requests and {r["model"] for r in server.requests} == {"local-model"}
    table = ExperimentOutput.load(out / "experiments" / "efficiency.json").tables[0]
    rows = {row[0]: dict(zip(table.columns, row)) for row in table.rows}
    for variant, folder in (("LERE", "lere"), ("EUREKA", "eureka")):
        assert rows[variant]["LLM queries"] == len(list((out / "layout_0" / "evolution" / folder / "llm").glob(
            "request_*.json")))
    assert rows["LERE"]["LLM queries"] + rows["EUREKA"]["LLM queries"] == len(server.requests)
    per_request = 100 + len(GOOD_REPLY) // 4  # the scripted server's usage record
    assert rows["LERE"]["tokens"] + rows["EUREKA"]["tokens"] == per_request * len(server.requests)
    claim = {c["claim"]: c for c in json.loads((out / "summary.json").read_text())["claims"]}
    queries = claim["LERE needs fewer LLM queries than EUREKA"]
    assert queries["rule"] == "count" and queries["ours"].startswith(f"{rows['LERE']['LLM queries']} vs "
                                                                     f"{rows['EUREKA']['LLM queries']}")
    assert "designer: openai" in (out / "report.md").read_text()


def test_reproduce_with_openai_and_no_key_fails_before_running(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    out = tmp_path / "nokey"
    assert main(["reproduce", "--preset", "smoke", "--designer", "openai", "--out", str(out), "--no-progress"]) == 2
    assert "OPENAI_API_KEY" in capsys.readouterr().err and not out.exists()


@pytest.mark.slow  # five evolution runs beside the structure rows: ~3 min on 2 cores
def test_ablation_structure_rows_train_every_seed_of_the_preset(tmp_path, monkeypatch):
    """Full LERE / Only Global / Only Local rest on every training seed (the claims' paired samples hold one row
    per seed), and each table cell is the mean over those seeds' test episodes."""
    import dataclasses

    from lere.experiments.presets import PRESETS

    monkeypatch.setitem(PRESETS, "smoke", dataclasses.replace(PRESETS["smoke"], seeds=(0, 1)))
    out = tmp_path / "r"
    assert main(["reproduce", "--preset", "smoke", "--only", "ablation", "--out", str(out), "--no-progress"]) == 0
    ablation = ExperimentOutput.load(out / "layout_0" / "experiments" / "ablation.json")
    table = next(t for t in ablation.tables if t.name == "ablation")
    rows = {(row[0], "LERE-paper" if row[1] == "the paper's R_opt" else row[0]): row for row in table.rows}
    for variant, family, label in (("Full LERE", "LERE-paper", "LERE-paper-FM"),
                                   ("Only Global", "Only Global", "OnlyGlobal-FM"),
                                   ("Only Local", "Only Local", "OnlyLocal-FM")):
        sample = ablation.samples[f"{family}-FM:fm"]
        assert len(sample["S_ep"]) == 2 and sample["budget"]["training_seeds"] == [0, 1], variant
        results = [json.loads(p.read_text()) for p in (out / "layout_0" / "runs").glob("*/result.json")]
        by_seed = {r["seed"]: r["tests"]["fm"]["S_ep"] for r in results if r["name"].startswith(f"{label}-N6-s")}
        stored = [by_seed[0], by_seed[1]]
        assert stored == sample["S_ep"], variant
        values = [x for seed in stored for x in seed]
        assert rows[(variant, family)][2] == pytest.approx(sum(values) / len(values), rel=1e-12), variant
