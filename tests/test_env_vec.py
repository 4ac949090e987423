"""UavCellFreeVecEnv against its independent truth, the same seeds run one by one by UavCellFreeEnv:
observations, rewards, S_ep and PER_ep to 1e-12 for IM and FM, E = 1 and 3, seeded and continued
episodes; the batched flight and radio streams; bad input."""

from __future__ import annotations

import numpy as np
import pytest

from lere.config import RadioParams, ScenarioConfig
from lere.env import UavCellFreeEnv, UavCellFreeVecEnv

TOL = dict(rtol=0.0, atol=1e-12)


def small_config(**kw) -> ScenarioConfig:
    base = dict(episode_length=6, se_window=3, radio=RadioParams(realizations=30))
    base.update(kw)
    return ScenarioConfig(**base)


def episode_actions(env, action_seed: int) -> np.ndarray:
    """(T, M, A) actions beyond the box too (the env clips them)."""
    rng = np.random.default_rng(action_seed)
    return rng.uniform(-1.2, 1.2, (env.config.episode_length, env.n_agents, env.action_dim))


def run_alone(config, motion, seed, actions, env=None):
    env = UavCellFreeEnv(config, motion=motion) if env is None else env
    obs, rewards = [env.reset_arrays(seed=seed)], []
    for a in actions:
        o, r, done, _ = env.step_arrays(a)
        obs.append(o)
        rewards.append(r)
    assert done
    return np.stack(obs), np.stack(rewards), env.episode_metrics(), env


def run_batched(vec, seeds, actions):
    """actions (E, T, M, A) -> obs (E, T+1, M, O), rewards (E, T, M), metrics per env."""
    obs, rewards = [vec.reset_arrays(seeds)], []
    for t in range(actions.shape[1]):
        o, r, done, infos = vec.step_arrays(actions[:, t])
        assert done.shape == (vec.num_envs,) and len(infos) == vec.num_envs
        obs.append(o)
        rewards.append(r)
    assert done.all()
    return np.stack(obs, axis=1), np.stack(rewards, axis=1), vec.episode_metrics()


def assert_same(batched, alone):
    obs, rewards, metrics = batched
    for e, (o, r, m) in enumerate(alone):
        np.testing.assert_allclose(obs[e], o, **TOL, err_msg=f"obs of env {e}")
        np.testing.assert_allclose(rewards[e], r, **TOL, err_msg=f"rewards of env {e}")
        for key in ("S_ep", "PER_ep"):
            assert metrics[e][key] == pytest.approx(m[key], abs=1e-12), (e, key)


@pytest.mark.parametrize("motion", ["im", "fm"])
@pytest.mark.parametrize("seeds", [(7,), (0, 11, 12345)])
def test_batched_episodes_equal_the_same_seeds_alone(motion, seeds):
    config = small_config()
    vec = UavCellFreeVecEnv(config, motion=motion, num_envs=len(seeds))
    actions = np.stack([episode_actions(vec, 100 + s) for s in seeds])
    alone = [run_alone(config, motion, s, a)[:3] for s, a in zip(seeds, actions)]
    assert_same(run_batched(vec, list(seeds), actions), alone)
    assert vec.obs_dim == alone[0][0].shape[-1] and vec.observation_space.shape == (len(seeds), 4, vec.obs_dim)


@pytest.mark.parametrize("motion", ["im", "fm"])
def test_continued_episodes_and_fixed_layout_equal_the_lone_envs(motion):
    # reset_arrays(None) continues each sub-environment's seed sequence, as reset_arrays() does alone;
    # the fixed UE layout and a second episode reuse every stream path
    config = small_config(ue_layout="fixed")
    seeds = [3, 4, 5]
    vec = UavCellFreeVecEnv(config, motion=motion, num_envs=3)
    first = np.stack([episode_actions(vec, s) for s in seeds])
    second = np.stack([episode_actions(vec, 50 + s) for s in seeds])
    envs = [run_alone(config, motion, s, a)[3] for s, a in zip(seeds, first)]
    run_batched(vec, seeds, first)
    alone = [run_alone(config, motion, None, a, env=env)[:3] for env, a in zip(envs, second)]
    assert_same(run_batched(vec, None, second), alone)
    assert [env.episode_seed for env in vec.envs] == [env.episode_seed for env in envs]


def test_fm_disturbances_come_from_each_sub_environments_stream():
    # with disturbances on (the default), a sub-environment's flight must not depend on its neighbours:
    # env 0 of a batch {0, 1} and env 0 of a batch {0, 2} fly the same trajectory
    config = small_config()
    assert config.flight.disturbance
    positions = []
    for other in (1, 2):
        vec = UavCellFreeVecEnv(config, motion="fm", num_envs=2)
        vec.reset_arrays([0, other])
        vec.step_arrays(np.full((2, vec.n_agents, vec.action_dim), 0.5))
        positions.append(vec.uav_positions[0])
    np.testing.assert_array_equal(positions[0], positions[1])


def test_records_and_options_per_sub_environment():
    config = small_config()
    vec = UavCellFreeVecEnv(config, motion="im", num_envs=2, keep_records=True)
    q0 = np.array([[100.0, 100.0, 100.0], [900.0, 100.0, 100.0], [100.0, 900.0, 100.0], [900.0, 900.0, 100.0]])
    vec.reset_arrays([1, 2], options=[{"uav_positions": q0}, None])
    np.testing.assert_array_equal(vec.envs[0].uav_positions, q0)
    assert not np.array_equal(vec.envs[1].uav_positions, q0)
    for _ in range(config.episode_length):
        vec.step_arrays(np.zeros((2, vec.n_agents, vec.action_dim)))
    records = [env.episode_record() for env in vec.envs]
    assert [len(r) for r in records] == [config.episode_length] * 2
    with pytest.raises(RuntimeError, match="episode ended"):
        vec.step_arrays(np.zeros((2, vec.n_agents, vec.action_dim)))


def test_bad_input():
    config = small_config()
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match="num_envs"):
            UavCellFreeVecEnv(config, num_envs=bad)
    with pytest.raises(ValueError, match="motion"):
        UavCellFreeVecEnv(config, motion="teleport", num_envs=2)
    vec = UavCellFreeVecEnv(config, motion="im", num_envs=2)
    with pytest.raises(ValueError, match="seeds must be None or a sequence of num_envs = 2"):
        vec.reset_arrays([1, 2, 3])
    with pytest.raises(ValueError, match="options must be None or a sequence"):
        vec.reset_arrays([1, 2], options={"uav_positions": None})
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        vec.reset_arrays([1, -2])
    with pytest.raises(RuntimeError, match="call reset"):
        vec.step_arrays(np.zeros((2, vec.n_agents, vec.action_dim)))
    vec.reset_arrays([1, 2])
    with pytest.raises(ValueError, match=r"actions must have shape \(num_envs, M, 3\+K\) = \(2, 4, 13\)"):
        vec.step_arrays(np.zeros((vec.n_agents, vec.action_dim)))
    actions = np.zeros((2, vec.n_agents, vec.action_dim))
    actions[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="uav_2"):
        vec.step_arrays(actions)
