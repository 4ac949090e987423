"""The env is physics and radio; the reward is applied on top (docs/design.md "Layers").

``step_record`` scored with ``score_step`` must be exactly ``step_arrays``; the rollout scores with the reward
it is given and nothing else; the typed term statistics agree with an independent re-scoring of the logged
episode, and their flat form round-trips.
"""

from __future__ import annotations

import numpy as np
import pytest

from lere.config import RadioParams, ScenarioConfig
from lere.env import UavCellFreeEnv, UavCellFreeVecEnv
from lere.evolution.feedback import episode_summary, feedback_entry
from lere.marl.rollout import run_episode, run_episodes_batched
from lere.rewards import EpisodeTermStats, Moments, TermStatistics, get_reward, score_step

SC = ScenarioConfig(n_uavs=3, n_ues=5, episode_length=6, se_window=2,
                    radio=RadioParams(realizations=8, eval_realizations=8))


class CountingReward:
    """A reward that counts its evaluations (to see who scores what)."""

    def __init__(self, base):
        self.base, self.calls, self.name = base, 0, f"counting-{base.name}"

    def evaluate(self, record):
        self.calls += 1
        return self.base.evaluate(record)


def _actions(seed: int, env) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (SC.episode_length, env.n_agents, env.action_dim))


@pytest.mark.parametrize("motion", ["fm", "im"])
def test_step_record_scored_equals_step_arrays(motion):
    reward = get_reward("human")
    face = UavCellFreeEnv(SC, motion=motion, reward=reward)
    core = UavCellFreeEnv(SC, motion=motion)  # its own reward (lere_opt) is never used below
    face.reset_arrays(seed=4)
    core.reset_arrays(seed=4)
    for a in _actions(0, face):
        obs_f, r_f, done_f, info = face.step_arrays(a)
        obs_c, record, done_c = core.step_record(a)
        r_c, breakdown = score_step(reward, record)
        np.testing.assert_array_equal(obs_f, obs_c)
        np.testing.assert_array_equal(r_f, r_c)
        np.testing.assert_array_equal(info["record"].q_act, record.q_act)
        assert info["reward_terms"].global_terms == breakdown.global_terms
        assert done_f == done_c
    assert face.episode_metrics() == core.episode_metrics()


def test_rollout_scores_with_the_given_reward_and_only_when_asked():
    counting = CountingReward(get_reward("eureka"))
    env = UavCellFreeEnv(SC, motion="fm")
    actions = iter(_actions(1, env))
    got = []
    run_episode(env, lambda obs: next(actions), seed=7, on_step=lambda tr: got.append(tr.rewards), reward=counting)
    assert counting.calls == SC.episode_length  # once per slot, by the rollout, not by the env

    ref = UavCellFreeEnv(SC, motion="fm", reward=get_reward("eureka"))
    ref.reset_arrays(seed=7)
    for a, r in zip(_actions(1, env), got):
        np.testing.assert_array_equal(ref.step_arrays(a)[1], r)

    unscored = CountingReward(get_reward("eureka"))
    actions = iter(_actions(1, env))
    rollout = run_episode(env, lambda obs: next(actions), seed=7, reward=unscored)
    assert unscored.calls == 0  # no on_step: nobody reads a reward, none is computed
    assert rollout.metrics == ref.episode_metrics()


def test_batched_rollout_scores_each_sub_environment_once_per_slot():
    counting = CountingReward(get_reward("human"))
    vec = UavCellFreeVecEnv(SC, motion="fm", num_envs=2)
    rewards = {0: [], 1: []}
    run_episodes_batched(vec, lambda obs: np.zeros((2, vec.n_agents, vec.action_dim)), [3, 5],
                         on_step=lambda e, tr: rewards[e].append(tr.rewards), reward=counting)
    assert counting.calls == 2 * SC.episode_length
    for e, seed in enumerate((3, 5)):
        alone = UavCellFreeEnv(SC, motion="fm", reward=get_reward("human"))
        alone.reset_arrays(seed=seed)
        for r in rewards[e]:
            np.testing.assert_array_equal(alone.step_arrays(np.zeros((SC.n_uavs, alone.action_dim)))[1], r)


def test_score_step_rejects_a_bad_total_naming_the_reward():
    env = UavCellFreeEnv(SC, motion="im")
    env.reset_arrays(seed=0)
    _, record, _ = env.step_record(np.zeros((SC.n_uavs, env.action_dim)))

    class Bad:
        name = "bad-reward"

        def __init__(self, total):
            self.total = total

        def evaluate(self, record):
            return type("B", (), {"total": self.total})()

    with pytest.raises(ValueError, match="bad-reward.*shape"):
        score_step(Bad(np.zeros(SC.n_uavs + 1)), record)
    with pytest.raises(ValueError, match="bad-reward.*finite: False"):
        score_step(Bad(np.array([0.0, np.nan, 1.0])), record)


def test_term_statistics_match_an_offline_rescoring_of_the_logged_episode():
    """Online accumulation (rollout) and offline re-scoring of the kept episode are two computations of the
    same statistics: returns, every component and every state metric must agree."""
    reward = get_reward("lere_opt")
    env = UavCellFreeEnv(SC, motion="fm", keep_records=True)
    acc = EpisodeTermStats(SC.n_uavs)
    actions = iter(_actions(2, env))
    run_episode(env, lambda obs: next(actions), seed=11, reward=reward,
                on_step=lambda tr: acc.add(tr.rewards, tr.info["reward_terms"], tr.info["record"]))
    online = acc.summary()
    metrics = env.episode_metrics()
    offline = episode_summary(reward, env.episode_record(), s_ep=metrics["S_ep"], per_ep=metrics["PER_ep"])
    entry = feedback_entry(online, reward.weights, episode=None, s_ep=metrics["S_ep"], per_ep=metrics["PER_ep"])
    assert entry.keys() == offline.keys()
    assert entry["return"] == pytest.approx(offline["return"], rel=1e-12)
    assert entry["components"].keys() == offline["components"].keys()
    for key, value in offline["components"].items():
        assert entry["components"][key] == pytest.approx(value, rel=1e-9, abs=1e-12)
    assert entry["local_metrics"].keys() == offline["local_metrics"].keys() == {
        "PER", "position_error", "speed", "SE_share"}
    for key, value in offline["local_metrics"].items():
        assert entry["local_metrics"][key] == pytest.approx(value, rel=1e-9, abs=1e-12)
    # a global term is the same for every agent
    assert all(m.var == 0.0 for (kind, _), m in online.components.items() if kind == "global")


def test_term_statistics_flat_form_round_trips_and_averages():
    a = TermStatistics(Moments(2.0, 0.5), {("global", "g"): Moments(1.0, 0.0), ("local", "l"): Moments(3.0, 0.25)},
                       {"PER": Moments(0.1, 0.01)})
    b = TermStatistics(Moments(4.0, 1.5), {("global", "g"): Moments(3.0, 0.0), ("local", "l"): Moments(1.0, 0.75)},
                       {"PER": Moments(0.3, 0.03)})
    assert TermStatistics.from_row({**a.to_row(), "S_ep": 5.0, "episode": 3}) == a
    mean = TermStatistics.average([a, b])
    assert mean.agent_return == Moments(3.0, 1.0)
    assert mean.components[("local", "l")] == Moments(2.0, 0.5)
    assert mean.metrics["PER"] == Moments(pytest.approx(0.2), pytest.approx(0.02))
    # a periodic-evaluation row stored by an earlier version (state metrics as unweighted 'metric:' local terms)
    old = TermStatistics.from_row({"return": 1.0, "local/metric:PER/mean": 0.2, "local/metric:PER/var": 0.01,
                                   "local/l/mean": 3.0})
    assert old.metrics == {"PER": Moments(0.2, 0.01)} and old.components == {("local", "l"): Moments(3.0, 0.0)}
    with pytest.raises(ValueError, match="return"):
        TermStatistics.from_row({"S_ep": 1.0})
    with pytest.raises(ValueError, match="at least one"):
        TermStatistics.average([])
