"""Every registered learner (``lere.marl.LEARNERS``): its config section, construction, training with exact
resume, reloading as itself and acting on a batch of episodes. A new learner's entry runs all of these."""

from __future__ import annotations

import dataclasses
import typing

import numpy as np
import pytest

from lere.config import ConfigError, LereConfig, MaddpgConfig, ScenarioConfig
from lere.env import UavCellFreeEnv
from lere.marl import LEARNERS, apply_preset, load_run, make_learner, train


def _config(learner: str) -> LereConfig:
    cfg = apply_preset(LereConfig(), "smoke")
    return dataclasses.replace(cfg, maddpg=dataclasses.replace(cfg.maddpg, learner=learner))


def test_the_registry_and_maddpg_config_name_the_same_learners():
    choices = dataclasses.fields(MaddpgConfig)[0]
    assert choices.name == "learner" and set(choices.metadata["choices"]) == set(LEARNERS)
    hints = typing.get_type_hints(MaddpgConfig)
    for name, spec in LEARNERS.items():
        assert hints[name] is spec.config, f"MaddpgConfig.{name} must be the section of {spec.config.__name__}"
        assert isinstance(getattr(MaddpgConfig(), name), spec.config)
    with pytest.raises(ConfigError, match="learner"):
        MaddpgConfig(learner="mappo")


@pytest.mark.parametrize("learner", sorted(LEARNERS))
def test_make_learner_builds_the_registered_class(learner):
    sc = ScenarioConfig(n_uavs=3, n_ues=5)
    agent = make_learner(sc, dataclasses.replace(MaddpgConfig(hidden=(16, 16)), learner=learner), seed=1)
    assert isinstance(agent, LEARNERS[learner].learner)
    assert agent.dims() == {"n_agents": 3, "obs_dim": UavCellFreeEnv(sc).obs_dim, "action_dim": 8}


@pytest.mark.parametrize("learner", sorted(LEARNERS))
def test_each_learner_trains_resumes_exactly_and_reloads_as_itself(tmp_path, learner):
    cfg = _config(learner)
    whole = train(cfg, "lere_opt", motion="fm", episodes=4, seed=2, out=tmp_path / "whole", progress=False)
    train(cfg, "lere_opt", motion="fm", episodes=2, seed=2, out=tmp_path / "part", progress=False)
    resumed = train(None, None, motion="fm", episodes=4, seed=2, out=tmp_path / "part", resume=True, progress=False)
    assert [h["return"] for h in resumed.history] == [h["return"] for h in whole.history]
    assert whole.history[-1]["updates"] > 0
    _, agent, _ = load_run(tmp_path / "whole")
    assert isinstance(agent, LEARNERS[learner].learner)
    obs = UavCellFreeEnv(cfg.scenario).reset_arrays(seed=0)
    np.testing.assert_array_equal(agent.act(obs), whole.agent.act(obs))


@pytest.mark.parametrize("learner", sorted(LEARNERS))
def test_acting_on_a_batch_of_episodes_equals_acting_on_each(learner):
    cfg = _config(learner)
    agent = make_learner(cfg.scenario, cfg.maddpg, seed=0)
    env = UavCellFreeEnv(cfg.scenario, motion="im")
    obs = np.stack([env.reset_arrays(seed=s) for s in (0, 1, 2)])
    batched = agent.act(obs)
    assert batched.shape == (3, agent.n_agents, agent.action_dim)
    for e in range(3):
        np.testing.assert_array_equal(batched[e], agent.act(obs[e]))
    explored = agent.behaviour_action(obs, step=0)
    assert explored.shape == batched.shape and np.all(np.abs(explored) <= 1.0)
    with pytest.raises(ValueError, match="obs must have shape"):
        agent.act(obs[..., :-1])
