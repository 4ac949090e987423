"""Baselines: K-means-PPA targets, assignment and power against independent computations, its advantage
over random actions on S_ep under IM and FM, and the plain random and hover policies."""

from __future__ import annotations

import itertools
from types import SimpleNamespace

import numpy as np
import pytest

from lere.baselines import POLICIES, HoverPolicy, KMeansPPA, RandomPolicy, kmeans_targets, make_policy, ppa_power
from lere.config import RadioParams, ScenarioConfig
from lere.env import Policy, UavCellFreeEnv


class MeanSeReward:
    name = "test-mean-se"

    def evaluate(self, record):
        return SimpleNamespace(total=np.full(record.n_uavs, record.se_mean), global_terms={}, local_terms={})


def make_env(motion, episode_length=25, **kw):
    cfg = ScenarioConfig(episode_length=episode_length, radio=RadioParams(realizations=30), **kw)
    return UavCellFreeEnv(cfg, motion=motion, reward=MeanSeReward())


def run(env, policy, seed):
    obs = env.reset_arrays(seed=seed)
    policy.reset(env)
    done, infos = False, []
    while not done:
        obs, _, done, info = env.step_arrays(policy.act(obs, env))
        infos.append(info)
    return env.episode_metrics(), infos


def test_registry_and_protocol():
    assert set(POLICIES) == {"kmeans-ppa", "lloyd-ppa", "random", "hover"}
    for name in POLICIES:
        p = make_policy(name, seed=3)
        assert isinstance(p, Policy) and p.name == name
    with pytest.raises(ValueError, match="kmeans-ppa"):
        make_policy("greedy")
    with pytest.raises(ValueError, match="seed"):
        RandomPolicy(seed=-1)


def test_kmeans_targets_are_lloyd_fixed_points_with_optimal_assignment():
    rng = np.random.default_rng(0)
    ue = rng.uniform(0, 1000, (30, 2))
    uav = np.column_stack([rng.uniform(0, 1000, (4, 2)), np.full(4, 120.0)])
    tgt = kmeans_targets(ue, uav, 90.0, n_init=10, random_state=0)
    assert np.all(tgt[:, 2] == 90.0)
    # each centre is the mean of the UEs nearest to it (Lloyd's fixed point)
    nearest = np.argmin(np.linalg.norm(ue[:, None] - tgt[None, :, :2], axis=2), axis=1)
    for c in range(4):
        np.testing.assert_allclose(tgt[c, :2], ue[nearest == c].mean(axis=0), atol=1e-6)
    # the assignment minimises the total distance over all 4! permutations
    best = min(sum(np.linalg.norm(uav[i] - tgt[j]) for i, j in enumerate(perm))
               for perm in itertools.permutations(range(4)))
    assert np.linalg.norm(uav - tgt, axis=1).sum() == pytest.approx(best)


def test_fewer_ues_than_uavs_leaves_surplus_uavs_in_place():
    ue = np.array([[100.0, 100.0], [900.0, 900.0]])
    uav = np.array([[110.0, 90, 60], [500, 500, 60], [890, 910, 60], [10, 990, 60]])
    tgt = kmeans_targets(ue, uav, 100.0, n_init=4, random_state=0)
    np.testing.assert_allclose(tgt[0], [100, 100, 100])
    np.testing.assert_allclose(tgt[2], [900, 900, 100])
    np.testing.assert_array_equal(tgt[[1, 3]], uav[[1, 3]])


def test_ppa_power_proportional_to_beta():
    beta = np.array([[1e-9, 3e-9, 6e-9], [2e-10, 2e-10, 4e-10]])
    rho = ppa_power(beta)
    np.testing.assert_allclose(rho, [[0.1, 0.3, 0.6], [0.25, 0.25, 0.5]])
    with pytest.raises(ValueError, match="beta"):
        ppa_power(np.array([[0.0, 1.0]]))


def test_kmeans_ppa_realizes_its_power_and_reaches_targets_under_im():
    # a large gain makes every beta ratio reachable, so the realized rho must equal beta / sum beta exactly
    env = make_env("im", episode_length=15, power_action_gain=30.0)
    policy = KMeansPPA(seed=0)
    obs = env.reset_arrays(seed=2)
    policy.reset(env)
    assert policy.altitude in policy.altitude_scores
    assert policy.altitude_scores[policy.altitude] == max(policy.altitude_scores.values())
    for _ in range(env.config.episode_length):
        beta_now = env.beta.copy()
        obs, _, _, info = env.step_arrays(policy.act(obs, env))
        np.testing.assert_allclose(info["record"].rho, ppa_power(beta_now), rtol=1e-9)
    # 15 slots of up to 50 m cover the whole area: every UAV is at its target, exactly (IM)
    np.testing.assert_allclose(env.uav_positions, policy.targets, atol=1e-9)


def test_kmeans_ppa_flies_toward_its_targets_under_fm():
    env = make_env("fm", episode_length=30)
    policy = KMeansPPA(seed=0)
    _, infos = run(env, policy, seed=5)
    start = np.linalg.norm(infos[0]["record"].q_start - policy.targets, axis=1)
    end = np.linalg.norm(env.uav_positions - policy.targets, axis=1)
    assert np.all(end < np.maximum(0.2 * start, 10.0))


@pytest.mark.parametrize("motion", ["im", "fm"])
def test_kmeans_ppa_beats_random_actions(motion):
    gains = []
    for seed in (0, 1):
        s_km, _ = run(make_env(motion), KMeansPPA(seed=0), seed)
        s_rand, _ = run(make_env(motion), RandomPolicy(seed=0), seed)
        gains.append(s_km["S_ep"] - s_rand["S_ep"])
    assert min(gains) > 0.5, gains


def test_random_policy_reproducible_per_episode():
    env = make_env("im", episode_length=5)
    p = RandomPolicy(seed=4)
    obs = env.reset_arrays(seed=1)
    p.reset(env)
    a1 = p.act(obs, env)
    p.act(obs, env)
    p.reset(env)
    np.testing.assert_array_equal(p.act(obs, env), a1)
    assert a1.shape == (env.n_agents, env.action_dim) and np.all(np.abs(a1) <= 1.0)
    q = RandomPolicy(seed=5)
    q.reset(env)
    assert not np.array_equal(q.act(obs, env), a1)


@pytest.mark.parametrize("motion", ["im", "fm"])
def test_hover_policy_holds_position_with_uniform_power(motion):
    env = make_env(motion, episode_length=6)
    _, infos = run(env, HoverPolicy(), seed=3)
    for info in infos:
        r = info["record"]
        np.testing.assert_array_equal(r.q_tgt, np.clip(r.q_start, env.config.region_low, env.config.region_high))
        np.testing.assert_allclose(r.rho, 1.0 / env.config.n_ues, rtol=1e-9)
    if motion == "im":
        np.testing.assert_array_equal(infos[-1]["record"].q_act, infos[0]["record"].q_start)
