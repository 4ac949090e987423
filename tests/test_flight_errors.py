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
    names = {"coupled_gt_pure_horizontal", "coupled_gt_pure_vertical", "abs_dz_increases_per", "descent_gt_ascent",
             "per_rises_with_speed", "per_rises_with_theta_v", "heading_deviation_increases_per"}
    assert {t["name"] for t in summary["trends"]} == {t["name"] for t in summary["trends_dz15"]} == names
    for trend in summary["trends"] + summary["trends_dz15"]:
        assert trend["verdict"] in {"shown", "partly shown", "not shown"}
        assert trend["holds"] == (trend["verdict"] == "shown") and trend["statement"] and trend["evidence"]
        assert 0.0 <= trend["fraction_agreeing"] <= 1.0
    text = (out / "summary.txt").read_text()
    assert "50 m horizontal move" in text and "1 m horizontal step" in text and "coupled" in text
    assert summary["profile"] == "paper" and set(summary["loop_modes"]) == {"horizontal", "vertical", "heading"}
    assert f"damping {summary['loop_modes']['horizontal']['damping']:.3f}" in text


def test_the_default_grids_reach_the_cap_limited_regime():
    # +-30 m takes 15 s at the 2 m/s descent cap: far beyond one 6 s slot
    for name in ("quick", "paper"):
        assert min(PRESETS[name].dz) == -30.0 and max(PRESETS[name].dz) == 30.0


def test_coupled_vs_pure_comparisons_are_counted_separately(smoke):
    # smoke grid: dxy {10, 30, 50} x dz {-10, 10}: each coupled point is compared once with its pure
    # horizontal (dxy, 0) and once with its pure vertical (0, dz) move
    _, summary = smoke
    by_name = {t["name"]: t for t in summary["trends"]}
    pa = {(r["dxy_m"], r["dz_m"]): r["per_mean"] for r in summary["panels"]["a"]}
    coupled = [(d, z) for d in (10.0, 30.0, 50.0) for z in (-10.0, 10.0)]
    for name in ("coupled_gt_pure_horizontal", "coupled_gt_pure_vertical"):
        assert by_name[name]["comparisons"] == 6
    horizontal = np.mean([pa[(d, z)] > pa[(d, 0.0)] for d, z in coupled])
    vertical = np.mean([pa[(d, z)] > pa[(0.0, z)] for d, z in coupled])
    assert by_name["coupled_gt_pure_horizontal"]["fraction_agreeing"] == pytest.approx(horizontal)
    assert by_name["coupled_gt_pure_vertical"]["fraction_agreeing"] == pytest.approx(vertical)


def test_csv_rows_match_the_grid(smoke):
    out, _ = smoke
    pr = PRESETS["smoke"]
    rows = list(csv.DictReader((out / "fig4a_per_vs_displacement.csv").open()))
    assert len(rows) == len(pr.dxy) * len(pr.dz) - 1               # (0, 0) has no PER
    assert all(int(r["n"]) == 1 for r in rows)  # facing its move, every direction gives the same PER: one run
    assert all(math.isfinite(float(r["per_mean"])) and float(r["per_mean"]) >= 0 for r in rows)
    rows_b = list(csv.DictReader((out / "fig4b_per_vs_speed.csv").open()))
    assert len(rows_b) == 2 * len(pr.speeds)


def test_panel_a_equals_a_direct_fm_run(smoke):
    # The world is invariant under rotations about z, so with the UAV facing its move the PER does not depend on
    # the azimuth: the study flies one run along +x, and it equals a direct one.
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
    assert summary["flight_params"]["profile"] == "paper"
    assert "Trends the paper states" in capsys.readouterr().out
    assert main(["flight-errors", "--preset", "smoke", "--out", str(tmp_path / "p"), "--config", str(cfg),
                 "--no-progress", "--flight-profile", "px4"]) == 0
    px4 = json.loads((tmp_path / "p" / "summary.json").read_text())
    assert px4["profile"] == "px4" and px4["flight_params"]["k_le"] == [6.5, 6.5, 2.8]
    assert px4["flight_params"]["mass"] == 1.4
    assert px4["step_1m"]["overshoot"] < 0.01 < summary["step_1m"]["overshoot"]
