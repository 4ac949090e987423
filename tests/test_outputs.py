"""The pictures a user looks at: what they show, and what they say when there is little to show."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np


def _episode(rng: np.random.Generator, t: int = 6, m: int = 3, k: int = 5) -> dict[str, np.ndarray]:
    q0 = np.tile(np.column_stack([rng.uniform(0, 400, (m, 2)), np.full(m, 100.0)])[None], (t, 1, 1))
    q_tgt = q0 + np.cumsum(rng.normal(0, 10, (t, m, 3)), axis=0)
    ue = np.tile(np.column_stack([rng.uniform(0, 400, (k, 2)), np.zeros(k)])[None], (t, 1, 1))
    return {"q_tgt": q_tgt, "q_act": q_tgt + rng.normal(0, 2, (t, m, 3)), "q_start": q0, "ue_pos": ue}


def test_the_trajectory_figure_shows_several_test_seeds(tmp_path):
    from lere.marl.plots import TRAJECTORY_PANELS, plot_trajectories

    rng = np.random.default_rng(0)
    episodes = [_episode(rng) for _ in range(TRAJECTORY_PANELS + 2)]
    plot_trajectories(episodes, tmp_path / "many.png", title="t", labels=[f"seed {i}" for i in range(6)])
    plot_trajectories(episodes[0], tmp_path / "one.png")
    for name in ("many.png", "one.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _result(s_ep: list[float], updates: int) -> SimpleNamespace:
    rounds = [{"round": i, "candidates": [{"S_ep": s, "PER_ep": 0.1}]} for i, s in enumerate(s_ep)]
    best = [{"round": i, "name": f"c{i}", "S_ep": s, "PER_ep": 0.1, "tied_with": [], "updates": {f"c{i}": updates}}
            for i, s in enumerate(s_ep)]
    return SimpleNamespace(method="lere", rounds=rounds, per_round_best=best)


def test_flat_evolution_curves_say_why(tmp_path):
    from lere.evolution.report import _flat_note, plot_rounds

    assert "no candidate learned at this budget" in _flat_note(_result([3.1, 3.1], updates=0))
    assert "cannot tell apart" in _flat_note(_result([3.1, 3.1 + 1e-6], updates=500))
    assert _flat_note(_result([3.1, 4.2], updates=500)) == ""
    plot_rounds(_result([3.1, 3.1], updates=0), tmp_path / "evolution.png")
    assert (tmp_path / "evolution.png").stat().st_size > 0
