"""The oracle's static search: against the closed-form optimum of one UAV serving one UE, and never
below its starting deployment."""

from __future__ import annotations

import numpy as np
import pytest

from lere.baselines.kmeans_ppa import kmeans_targets, ppa_mean_se
from lere.config import RadioParams, ScenarioConfig
from lere.experiments.oracle import STATIC_REALIZATIONS, static_search


def _bounds(sc: ScenarioConfig) -> list[tuple[float, float]]:
    return list(zip(np.tile(sc.region_low, sc.n_uavs), np.tile(sc.region_high, sc.n_uavs)))


def test_one_uav_one_ue_goes_right_above_the_ue_at_the_lowest_altitude():
    # Right above the UE the elevation is 90 deg, so the link is LoS at any height and the shortest
    # distance wins: the optimum is (x_ue, y_ue, z_min).
    sc = ScenarioConfig(n_uavs=1, n_ues=1, radio=RadioParams(n_pilots=1))
    ue = np.array([[620.0, 310.0, sc.radio.ue_height]])
    targets, score = static_search(sc, ue, np.array([[100.0, 900.0, 150.0]]), _bounds(sc), generations=60, seed=3)
    assert np.hypot(*(targets[0, :2] - ue[0, :2])) < 15.0
    assert targets[0, 2] < sc.altitude_range[0] + 10.0
    optimum = ppa_mean_se(np.array([[[620.0, 310.0, sc.altitude_range[0]]]]), ue, sc, STATIC_REALIZATIONS, seed=3)[0]
    assert score >= optimum - 0.05


def test_static_search_never_scores_below_its_start():
    sc = ScenarioConfig()
    rng = np.random.default_rng(0)
    ue = np.column_stack([rng.uniform(0.0, 1000.0, (sc.n_ues, 2)), np.full(sc.n_ues, sc.radio.ue_height)])
    start = kmeans_targets(ue[:, :2], rng.uniform(100.0, 900.0, (sc.n_uavs, 3)), 100.0, n_init=4, random_state=0)
    targets, score = static_search(sc, ue, start, _bounds(sc), generations=3, seed=5)
    start_score = ppa_mean_se(start[None], ue, sc, STATIC_REALIZATIONS, seed=5)[0]
    assert score >= start_score
    assert score == ppa_mean_se(targets[None], ue, sc, STATIC_REALIZATIONS, seed=5)[0]
    lo, hi = np.array(sc.region_low), np.array(sc.region_high)
    assert np.all((targets >= lo - 1e-9) & (targets <= hi + 1e-9))


def test_fm_scores_of_a_generation_equal_lone_fm_episodes():
    # the FM-scored stage flies a generation's candidates in one batched env; each score must be the
    # lone episode's, bit for bit, so batching changes the search's cost and nothing else
    from lere.env import UavCellFreeEnv, UavCellFreeVecEnv
    from lere.experiments.oracle import fm_score, fm_scores

    sc = ScenarioConfig(episode_length=4, se_window=2)
    rng = np.random.default_rng(4)
    lo, hi = np.array(sc.region_low), np.array(sc.region_high)
    sets = rng.uniform(lo, hi, (3, sc.n_uavs, 3))
    batched = fm_scores(UavCellFreeVecEnv(sc, motion="fm", num_envs=3, realizations=24), sets, seed=11)
    env = UavCellFreeEnv(sc, motion="fm", realizations=24)
    alone = [fm_score(env, targets, seed=11) for targets in sets]
    np.testing.assert_array_equal(batched, alone)
    assert len(set(alone)) == 3   # the candidates differ, so the equality pairs each with its own episode


def test_fm_scores_rejects_a_batch_of_the_wrong_shape():
    from lere.env import UavCellFreeVecEnv
    from lere.experiments.oracle import fm_scores

    sc = ScenarioConfig(episode_length=2, se_window=1)
    with pytest.raises(ValueError, match="target_sets must have shape"):
        fm_scores(UavCellFreeVecEnv(sc, motion="fm", num_envs=2, realizations=8), np.zeros((3, sc.n_uavs, 3)), seed=0)
