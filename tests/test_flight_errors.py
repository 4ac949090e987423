"""The Section IV flight-error study and its CLI: files, wiring against direct FM runs, determinism."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from lere.cli import main
from lere.config import FlightParams
from lere.experiments.flight_errors import PRESETS, run_flight_error_study
from lere.flight import QuadState, execute_fm

P = FlightParams()


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("fe")
    return out, run_flight_error_study(P, "smoke", out, seed=1, progress=False)


def test_writes_every_file_and_a_json_summary(smoke):
    out, summary = smoke
    for name in summary["files"]:
        assert (out / name).stat().st_size > 0
    assert json.loads((out / "summary.json").read_text()) == json.loads(json.dumps(summary))
    assert {t["name"] for t in summary["trends"]} == {"coupled_gt_pure", "abs_dz_increases_per", "descent_gt_ascent",
                                      "per_rises_with_speed", "per_rises_with_theta_v",
                                      "heading_deviation_increases_per"}
    for trend in summary["trends"]:
        assert trend["verdict"] in {"shown", "partly shown", "not shown"}
        assert trend["holds"] == (trend["verdict"] == "shown") and trend["statement"] and trend["evidence"]
        assert 0.0 <= trend["fraction_agreeing"] <= 1.0
    text = (out / "summary.txt").read_text()
    assert "50 m horizontal step" in text and "coupled" in text


def test_csv_rows_match_the_grid(smoke):
    out, _ = smoke
    pr = PRESETS["smoke"]
    rows = list(csv.DictReader((out / "fig4a_per_vs_displacement.csv").open()))
    assert len(rows) == len(pr.dxy) * len(pr.dz) - 1               # (0, 0) has no PER
    assert all(int(r["n"]) == pr.directions for r in rows)
    assert all(math.isfinite(float(r["per_mean"])) and float(r["per_mean"]) >= 0 for r in rows)
    rows_b = list(csv.DictReader((out / "fig4b_per_vs_speed.csv").open()))
    assert len(rows_b) == 2 * len(pr.speeds)


def test_panel_a_equals_a_direct_fm_run(smoke):
    # The world is invariant under rotations about z, so with the UAV facing its move the PER does
    # not depend on the random azimuth: every direction equals one direct run along +x.
    _, summary = smoke
    row = next(r for r in summary["panels"]["a"] if r["dxy_m"] == 10.0 and r["dz_m"] == -10.0)
    q0 = np.array([[0.0, 0.0, 100.0]])
    tgt = q0 + [10.0, 0.0, -10.0]
    p = FlightParams(disturbance=False)
    final, _ = execute_fm(QuadState.hover(q0, p), tgt, p)
    per = np.linalg.norm(final.position - tgt) / np.linalg.norm(tgt - q0)
    assert row["per_mean"] == pytest.approx(per, rel=1e-6)
    assert row["per_std"] < 1e-6


def test_same_seed_same_numbers(tmp_path, smoke):
    _, summary = smoke
    again = run_flight_error_study(P, "smoke", tmp_path, seed=1, progress=False)
    assert again["panels"] == summary["panels"]


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="preset"):
        run_flight_error_study(P, "huge", tmp_path)
    with pytest.raises(ValueError, match="params"):
        run_flight_error_study({"mass": 1.5}, "smoke", tmp_path)
    with pytest.raises(ValueError, match="seed"):
        run_flight_error_study(P, "smoke", tmp_path, seed=1.5)


def test_cli_runs_in_process(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[scenario.flight]\nmass = 1.4\n")
    assert main(["flight-errors", "--preset", "smoke", "--out", str(tmp_path / "o"), "--config", str(cfg),
                 "--no-progress", "--seed", "2"]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["flight_params"]["mass"] == 1.4 and summary["seed"] == 2
    assert "Trends the paper states" in capsys.readouterr().out
