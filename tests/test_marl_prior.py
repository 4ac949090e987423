"""The K-means observation prior: its clustering against an exhaustive optimum, its invariance to the
frame and order of an observation, the agents' agreement on one matching and one searched altitude
without talking, and that altitude against every fixed one."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from lere.baselines.kmeans_ppa import ppa_mean_se
from lere.config import MaddpgConfig, ScenarioConfig, SharedConfig
from lere.env import UavCellFreeEnv
from lere.marl.prior import ObservationPrior, kmeans_centres
from lere.marl.shared_learner import SharedMADDPG


def _inertia(points: np.ndarray, centres: np.ndarray) -> float:
    return float(((points[:, None] - centres[None]) ** 2).sum(-1).min(1).sum())


def _optimal_inertia(points: np.ndarray, n_clusters: int) -> float:
    """The K-means optimum by enumerating every partition into n_clusters non-empty clusters."""
    labels = np.array([lab for lab in itertools.product(range(n_clusters), repeat=len(points))
                       if len(set(lab)) == n_clusters])
    member = np.eye(n_clusters)[labels]                                            # (P, K, C)
    means = np.einsum("pkc,kd->pcd", member, points) / member.sum(1)[..., None]
    sq = ((points[None, :, None, :] - means[:, None]) ** 2).sum(-1)
    return float((sq * member).sum((1, 2)).min())


def test_kmeans_centres_reach_the_exhaustive_optimum():
    rng = np.random.default_rng(3)
    layouts = rng.uniform(0.0, 1000.0, (25, 8, 2))
    centres = kmeans_centres(layouts, 3)
    for points, found in zip(layouts, centres):
        assert _inertia(points, found) == pytest.approx(_optimal_inertia(points, 3), rel=1e-9)


def test_kmeans_centres_do_not_depend_on_the_frame_or_the_order():
    rng = np.random.default_rng(4)
    points = rng.uniform(0.0, 1000.0, (10, 2))
    base = np.sort(kmeans_centres(points[None], 4)[0], axis=0)
    for trial in range(5):
        perm = rng.permutation(10)
        shift = rng.uniform(-500.0, 500.0, 2)
        moved = kmeans_centres((points[perm] + shift)[None], 4)[0] - shift
        np.testing.assert_allclose(np.sort(moved, axis=0), base, atol=1e-9)


def _states(scenario: ScenarioConfig, seed: int, steps: int):
    env = UavCellFreeEnv(scenario, motion="fm")
    obs = env.reset_arrays(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        yield obs, env.uav_positions, env.ue_positions.copy(), env.ue_order.copy()
        obs, *_ = env.step_arrays(rng.uniform(-1, 1, (env.n_agents, env.action_dim)))


@pytest.mark.parametrize("seed", [0, 1])
def test_agents_agree_on_one_clustering_and_one_matching(seed):
    # Each agent computes from its own observation; the absolute targets must be the M distinct K-means
    # centres of the true layout, matched to the UAVs by the least total horizontal distance.
    from scipy.optimize import linear_sum_assignment

    sc = ScenarioConfig()
    prior = ObservationPrior(sc, 0.25, "kmeans-ppa")
    dq = np.asarray(sc.max_displacement)
    for obs, q, ue, order in _states(sc, seed, 6):
        assignment, action = (t.numpy() for t in prior.features(torch.as_tensor(obs, dtype=torch.float64)))
        centres = kmeans_centres(ue[None, :, :2], sc.n_uavs)[0]
        cost = np.linalg.norm(q[:, None, :2] - centres[None], axis=2)
        rows, cols = linear_sum_assignment(cost)
        expected = np.clip((centres[cols] - q[rows, :2]) / dq[:2], -1.0, 1.0)
        np.testing.assert_allclose(action[:, :2], expected, atol=1e-5)   # obs are float32
        mine = np.take_along_axis(assignment[:, :-1], np.argsort(order, axis=1), axis=1)  # UE index order
        np.testing.assert_array_equal(mine.sum(axis=0), np.ones(sc.n_ues))            # a partition of the UEs
        owner = np.linalg.norm(ue[:, None, :2] - centres[None], axis=2).argmin(axis=1)
        np.testing.assert_array_equal(mine.argmax(axis=0), np.argsort(cols)[owner])


@pytest.mark.parametrize("altitudes", [1, 7])
def test_joint_minibatch_prior_equals_the_per_agent_prior(altitudes):
    sc = ScenarioConfig()
    prior = ObservationPrior(sc, 0.25, "kmeans-ppa", altitudes)
    batch = np.stack([obs for obs, *_ in _states(sc, 5, 8)])                          # (B, M, O)
    per_agent = prior.features(torch.as_tensor(batch, dtype=torch.float64))
    joint = prior.features(torch.as_tensor(batch, dtype=torch.float64), joint=True)
    for a, b in zip(per_agent, joint):
        np.testing.assert_allclose(a.numpy(), b.numpy(), atol=1e-5)   # obs are float32


def test_kmeans_prior_learner_starts_at_its_prior_and_refuses_too_few_ues():
    sc = ScenarioConfig()
    config = MaddpgConfig(shared=SharedConfig(prior="kmeans-ppa"))
    agent = SharedMADDPG(sc, config, seed=0)
    obs = next(_states(sc, 2, 1))[0]
    prior = ObservationPrior(sc, config.shared.prior_altitude, "kmeans-ppa", config.shared.prior_altitudes)
    expected = prior_action = prior.action(torch.as_tensor(obs)).numpy()
    # the untrained residual is small, so the action stays near the prior (far steps saturate at the clip)
    assert np.abs(agent.act(obs) - np.clip(expected, -0.9, 0.9)).max() < 0.35
    assert prior_action.shape == (sc.n_uavs, 3 + sc.n_ues)
    with pytest.raises(ValueError, match="n_uavs"):
        ObservationPrior(ScenarioConfig(n_uavs=4, n_ues=3), 0.25, "kmeans-ppa")
    with pytest.raises(ValueError, match="kind"):
        ObservationPrior(sc, 0.25, "voronoi")
    for bad in (0, 65, True, 2.0):
        with pytest.raises(ValueError, match="altitudes"):
            ObservationPrior(sc, 0.25, "kmeans-ppa", bad)


def test_searched_altitude_is_shared_by_the_agents_and_beats_every_fixed_altitude():
    # A vertical reach of 150 m lets one step's action show the target altitude z_m + a_z dq_z unclipped.
    sc = ScenarioConfig(max_displacement=(50.0, 50.0, 150.0))
    prior = ObservationPrior(sc, 0.25, "kmeans-ppa", altitudes=7)
    candidates = np.linspace(*sc.altitude_range, 7)
    picked, table = [], []
    for seed in range(8):
        obs, q, ue, _ = next(_states(sc, 100 + seed, 1))
        action = prior.action(torch.as_tensor(obs)).numpy()
        altitude = q[:, 2] + action[:, 2] * sc.max_displacement[2]
        np.testing.assert_allclose(altitude, altitude[0], atol=1e-3)      # one altitude for all agents
        assert np.min(np.abs(candidates - altitude[0])) < 1e-3
        # An independent score: more draws, another seed, the true layout in the world frame.
        centres = kmeans_centres(ue[None, :, :2], sc.n_uavs)[0]
        sets = np.stack([np.column_stack([centres, np.full(sc.n_uavs, z)]) for z in candidates])
        scores = ppa_mean_se(sets, ue, sc, realizations=400, seed=99)
        picked.append(scores[np.argmin(np.abs(candidates - altitude[0]))])
        table.append(scores)
        assert picked[-1] >= scores.max() - 0.25
    assert np.mean(picked) > np.max(np.mean(table, axis=0))
