"""evaluate on the batched environment against its independent truth, the one-by-one run of the same
seeds: S_ep, PER_ep, returns, reward terms, closest pairs and records to 1e-12 for IM and FM, all
seeds at once and in uneven chunks; policies without act_batch stay one by one; bad input."""

from __future__ import annotations

import numpy as np
import pytest

from lere.config import MaddpgConfig, RadioParams, ScenarioConfig
from lere.env import UavCellFreeEnv
from lere.marl.evaluation import evaluate
from lere.marl.maddpg import MADDPG

SEEDS = (10_000, 10_001, 10_002, 10_003, 10_004)


def small_config() -> ScenarioConfig:
    return ScenarioConfig(episode_length=6, se_window=3, radio=RadioParams(realizations=30))


def learner_policy(config: ScenarioConfig, seed: int = 3):
    env = UavCellFreeEnv(config)
    return MADDPG(env.n_agents, env.obs_dim, env.action_dim, MaddpgConfig(hidden=(32, 32)), seed=seed).policy()


def assert_same_results(a, b):
    for name in ("S_ep", "PER_ep", "returns", "closest_pair"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0.0, atol=1e-12, err_msg=name)
    assert a.seeds == b.seeds
    for ta, tb in zip((t.to_row() for t in a.terms), (t.to_row() for t in b.terms), strict=True):
        assert ta.keys() == tb.keys()
        for key in ta:
            assert ta[key] == pytest.approx(tb[key], abs=1e-12), key


@pytest.mark.parametrize("motion", ["im", "fm"])
def test_batched_evaluation_equals_the_one_by_one_run(motion):
    config = small_config()
    policy = learner_policy(config)
    kw = dict(motion=motion, seeds=SEEDS, realizations=30)
    alone = evaluate(policy, config, num_envs=1, **kw)
    assert_same_results(evaluate(policy, config, **kw), alone)           # all five at once
    assert_same_results(evaluate(policy, config, num_envs=2, **kw), alone)  # chunks 2, 2, 1
    assert len(set(alone.S_ep.tolist())) == len(SEEDS)  # distinct episodes, not one repeated


def test_batched_evaluation_keeps_the_records():
    config = small_config()
    policy = learner_policy(config, seed=4)
    kw = dict(motion="fm", seeds=SEEDS[:3], realizations=30, keep_records=True)
    alone, batched = evaluate(policy, config, num_envs=1, **kw), evaluate(policy, config, **kw)
    for ra, rb in zip(alone.records, batched.records, strict=True):
        assert ra.meta == rb.meta
        for key, arr in ra.arrays.items():
            np.testing.assert_allclose(rb.arrays[key], arr, rtol=0.0, atol=1e-12, err_msg=key)


class CountingHover:
    """A policy with per-episode state and no act_batch: evaluation must run it one episode at a time."""

    name = "counting-hover"

    def __init__(self) -> None:
        self.live = None

    def reset(self, env) -> None:
        self.live = env

    def act(self, obs, env):
        assert env is self.live, "an episode was interleaved with another"
        return np.zeros((env.n_agents, env.action_dim))


def test_policies_without_act_batch_run_one_by_one():
    config = small_config()
    res = evaluate(CountingHover(), config, motion="im", seeds=SEEDS[:3], realizations=30)
    ref = evaluate(CountingHover(), config, motion="im", seeds=SEEDS[:3], realizations=30, num_envs=1)
    assert_same_results(res, ref)


@pytest.mark.parametrize("bad", [0, -2, 1.5, True])
def test_bad_num_envs(bad):
    with pytest.raises(ValueError, match="num_envs must be None or an integer >= 1"):
        evaluate(CountingHover(), small_config(), seeds=SEEDS[:1], num_envs=bad)
