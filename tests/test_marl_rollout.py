"""The shared episode loop against a loop written out by hand, and the seeding helpers."""

import dataclasses

import numpy as np

from lere.baselines import make_policy
from lere.config import ScenarioConfig
from lere.env import UavCellFreeEnv
from lere.marl import episode_seed, run_episode, run_policy_episode
from lere.marl.rollout import periodic_test_seeds


def small_scenario():
    sc = ScenarioConfig()
    radio = dataclasses.replace(sc.radio, realizations=8, eval_realizations=8)
    return dataclasses.replace(sc, episode_length=6, se_window=2, radio=radio)


def hand_loop(env, policy, seed):
    """What every trainer wrote before run_episode: reset, policy reset, act / step until done."""
    obs = env.reset_arrays(seed=seed)
    policy.reset(env)
    seen, done = [], False
    while not done:
        actions = policy.act(obs, env)
        obs, rewards, done, info = env.step_arrays(actions)
        seen.append((actions, rewards, obs, info["record"].q_act.copy()))
    return seen, env.episode_metrics()


def test_policy_episode_matches_the_hand_written_loop():
    sc = small_scenario()
    truth, truth_metrics = hand_loop(UavCellFreeEnv(sc, motion="fm"), make_policy("kmeans-ppa", seed=3), 7)
    seen = []
    rollout = run_policy_episode(UavCellFreeEnv(sc, motion="fm"), make_policy("kmeans-ppa", seed=3), 7,
                                 on_step=seen.append)
    assert rollout.slots == sc.episode_length == len(seen)
    assert rollout.metrics == truth_metrics
    assert rollout.env_seconds > 0.0
    for tr, (actions, rewards, next_obs, q_act) in zip(seen, truth):
        np.testing.assert_array_equal(tr.actions, actions)
        np.testing.assert_array_equal(tr.rewards, rewards)
        np.testing.assert_array_equal(tr.next_obs, next_obs)
        np.testing.assert_array_equal(tr.info["record"].q_act, q_act)


def test_transitions_chain_and_end_by_truncation():
    sc = small_scenario()
    env = UavCellFreeEnv(sc, motion="im")
    rng = np.random.default_rng(0)
    seen, resets = [], []
    run_episode(env, lambda obs: rng.uniform(-1, 1, (env.n_agents, env.action_dim)), 5, on_step=seen.append,
                on_reset=resets.append)
    assert resets == [env]
    assert [tr.t for tr in seen] == list(range(sc.episode_length))
    assert [tr.done for tr in seen] == [False] * (sc.episode_length - 1) + [True]
    for a, b in zip(seen, seen[1:]):
        np.testing.assert_array_equal(a.next_obs, b.obs)
    # the first observation is the reset's, which a fresh env with the same seed reproduces
    np.testing.assert_array_equal(seen[0].obs, UavCellFreeEnv(sc, motion="im").reset_arrays(seed=5))


def test_episode_seeds_are_deterministic_distinct_and_in_the_env_range():
    seeds = [episode_seed(0, e) for e in range(200)]
    assert seeds == [episode_seed(0, e) for e in range(200)]
    assert len(set(seeds)) == 200
    assert episode_seed(1, 0) != episode_seed(0, 0)
    assert all(0 <= s < 2**32 for s in seeds)


def test_periodic_test_seeds():
    class Mc:
        eval_seed, eval_episodes = 10_000, 3

    assert periodic_test_seeds(Mc()) == (10_000, 10_001, 10_002)
    assert periodic_test_seeds(Mc(), [4, np.int64(5)]) == (4, 5)
