"""UavCellFreeEnv: PettingZoo API, full-episode determinism, IM vs FM, the step record against
independent recomputation, observations, episode metrics and bad input."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from lere.config import FlightParams, RadioParams, ScenarioConfig
from lere.env import EpisodeRecord, StepRecord, UavCellFreeEnv, observation_dim, observation_layout
from lere.record import STEP_ARRAY_FIELDS


class MeanSeReward:
    """Test double of a reward object: every agent gets the mean SE minus its PER."""

    name = "test-mean-se"

    def evaluate(self, record: StepRecord) -> SimpleNamespace:
        return SimpleNamespace(total=record.se_mean - record.per, global_terms={"se": record.se_mean},
                               local_terms={"per": record.per})


def small_config(**kw) -> ScenarioConfig:
    base = dict(episode_length=8, radio=RadioParams(realizations=20))
    base.update(kw)
    return ScenarioConfig(**base)


def make_env(motion: str = "fm", **kw) -> UavCellFreeEnv:
    return UavCellFreeEnv(small_config(**kw), motion=motion, reward=MeanSeReward())


def run_episode(env: UavCellFreeEnv, seed: int, action_seed: int = 7):
    rng = np.random.default_rng(action_seed)
    obs = [env.reset_arrays(seed=seed)]
    records, rewards = [], []
    done = False
    while not done:
        o, r, done, info = env.step_arrays(rng.uniform(-1.0, 1.0, (env.n_agents, env.action_dim)))
        obs.append(o)
        rewards.append(r)
        records.append(info["record"])
    return np.stack(obs), np.stack(rewards), records


# ---------------------------------------------------------------------------------------------- API
@pytest.mark.filterwarnings("ignore:reset options")  # the API test passes a foreign option on purpose
@pytest.mark.parametrize("motion", ["im", "fm"])
def test_parallel_api(motion):
    parallel_api_test(make_env(motion), num_cycles=20)


@pytest.mark.filterwarnings("ignore:reset options")
def test_default_constructed_env_passes_the_api_test():
    parallel_api_test(UavCellFreeEnv(), num_cycles=3)


@pytest.mark.parametrize("motion", ["im", "fm"])
def test_parallel_seed(motion):
    # two envs reset with one seed step alike, infos included: PettingZoo compares them field by field
    parallel_seed_test(lambda: make_env(motion), num_cycles=5)


def test_default_reward_is_lere_opt():
    env = UavCellFreeEnv(small_config(), motion="im")
    assert getattr(env.reward, "name", None) == "lere_opt"
    env.reset_arrays(seed=0)
    _, r, _, info = env.step_arrays(np.zeros((env.n_agents, env.action_dim)))
    assert r.shape == (env.n_agents,) and np.all(np.isfinite(r))
    np.testing.assert_allclose(r, info["reward_terms"].total)


def test_spaces_and_attributes():
    env = make_env()
    cfg = env.config
    assert env.possible_agents == [f"uav_{i}" for i in range(cfg.n_uavs)]
    assert env.obs_dim == 18 + 7 * cfg.n_ues + 4 * (cfg.n_uavs - 1) == observation_dim(cfg)
    assert env.action_dim == 3 + cfg.n_ues and env.n_agents == cfg.n_uavs
    space = env.action_space("uav_0")
    assert space.shape == (3 + cfg.n_ues,) and np.all(space.low == -1) and np.all(space.high == 1)
    assert env.observation_space("uav_1") is env.observation_space("uav_1")
    assert env.state_space.shape == (cfg.n_uavs * env.obs_dim,)
    layout = observation_layout(cfg)
    covered = np.concatenate([np.arange(env.obs_dim)[s] for _, s in layout])
    np.testing.assert_array_equal(covered, np.arange(env.obs_dim))  # contiguous, no gaps or overlaps


def test_truncation_only_at_last_slot_and_agents_cleared():
    env = make_env("im")
    env.reset(seed=3)
    for t in range(env.config.episode_length):
        actions = {a: np.zeros(env.action_dim, dtype=np.float32) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(actions)
        assert not any(term.values())
        last = t == env.config.episode_length - 1
        assert all(v == last for v in trunc.values())
        assert set(infos["uav_1"]) == {"record", "reward_terms", "S_dl", "per", "position_error"}
        assert infos["uav_1"]["per"] == pytest.approx(float(infos["uav_1"]["record"]["per"][1]))
        assert isinstance(rew["uav_0"], float)
    assert env.agents == []
    with pytest.raises(RuntimeError, match="no live agents"):
        env.step({a: np.zeros(env.action_dim) for a in env.possible_agents})
    with pytest.raises(RuntimeError, match="reset"):
        env.step_arrays(np.zeros((env.n_agents, env.action_dim)))


# ---------------------------------------------------------------------------------------------- determinism
@pytest.mark.parametrize("motion", ["im", "fm"])
def test_full_episode_determinism(motion):
    o1, r1, rec1 = run_episode(make_env(motion), seed=11)
    o2, r2, rec2 = run_episode(make_env(motion), seed=11)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    for a, b in zip(rec1, rec2):
        for name in STEP_ARRAY_FIELDS:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    o3, _, _ = run_episode(make_env(motion), seed=12)
    assert not np.array_equal(o1, o3)


def test_unseeded_reset_continues_the_sequence():
    env_a, env_b = make_env("im"), make_env("im")
    first = env_a.reset_arrays(seed=5)
    second = env_a.reset_arrays()
    assert not np.array_equal(first, second)  # a new episode: UEs and initial state redrawn
    np.testing.assert_array_equal(env_b.reset_arrays(seed=5), first)
    np.testing.assert_array_equal(env_b.reset_arrays(), second)


def test_im_and_fm_share_ues_and_initial_state():
    im, fm = make_env("im"), make_env("fm")
    np.testing.assert_array_equal(im.reset_arrays(seed=2), fm.reset_arrays(seed=2))
    np.testing.assert_array_equal(im.ue_positions, fm.ue_positions)
    np.testing.assert_array_equal(im.flight_state.x, fm.flight_state.x)


# ---------------------------------------------------------------------------------------------- IM vs FM
def test_im_realizes_targets_exactly_and_fm_does_not():
    _, _, rec_im = run_episode(make_env("im"), seed=4)
    _, _, rec_fm = run_episode(make_env("fm"), seed=4)
    for r in rec_im:
        np.testing.assert_array_equal(r.q_act, r.q_tgt)
        assert np.all(r.per == 0.0) and np.all(r.position_error == 0.0)
        assert np.all(r.v == 0.0) and np.all(r.speed == 0.0)
    per_fm = np.array([r.per for r in rec_fm])
    assert np.all(per_fm >= 0.0) and per_fm.mean() > 0.01
    # the residual state carries over: FM ends slots still moving
    assert np.mean([r.speed.mean() for r in rec_fm]) > 0.1
    np.testing.assert_array_equal(rec_im[0].q_start, rec_fm[0].q_start)
    np.testing.assert_array_equal(rec_im[0].q_tgt, rec_fm[0].q_tgt)  # same first action, same start


# ---------------------------------------------------------------------------------------------- record
def test_record_fields_match_independent_recomputation():
    env = make_env("fm")
    cfg = env.config
    low, high = np.array(cfg.region_low), np.array(cfg.region_high)
    env.reset_arrays(seed=9)
    rng = np.random.default_rng(1)
    prev_x = env.flight_state.x.copy()
    for _ in range(3):
        a = rng.uniform(-1.3, 1.3, (env.n_agents, env.action_dim))  # partly out of range: clipped
        strongest_first = np.argsort(-env.beta, axis=1)  # power entry j is for the j-th strongest UE
        _, reward, _, info = env.step_arrays(a)
        r = info["record"]
        ac = np.clip(a, -1.0, 1.0)
        np.testing.assert_array_equal(r.q_start, prev_x[:, 0:3])
        np.testing.assert_array_equal(r.v_start, prev_x[:, 3:6])
        np.testing.assert_allclose(r.q_tgt, np.clip(prev_x[:, 0:3] + ac[:, :3] * cfg.max_displacement, low, high))
        s = 1.0 / (1.0 + np.exp(-cfg.power_action_gain * ac[:, 3:]))
        rho_ranked = s / np.maximum(1.0, s.sum(axis=1, keepdims=True))
        for m in range(env.n_agents):
            np.testing.assert_allclose(r.rho[m, strongest_first[m]], rho_ranked[m], rtol=1e-12)
        x = env.flight_state.x
        np.testing.assert_array_equal(r.q_act, x[:, 0:3])
        np.testing.assert_array_equal(r.v, x[:, 3:6])
        np.testing.assert_array_equal(r.attitude, x[:, 6:9])
        np.testing.assert_array_equal(r.omega, x[:, 9:12])
        err = np.linalg.norm(r.q_act - r.q_tgt, axis=1)
        disp = np.linalg.norm(r.q_tgt - r.q_start, axis=1)
        np.testing.assert_allclose(r.position_error, err)
        np.testing.assert_allclose(r.displacement, disp)
        np.testing.assert_allclose(r.per, err / np.maximum(disp, cfg.per_min_displacement))
        np.testing.assert_allclose(r.speed, np.linalg.norm(r.v, axis=1))
        np.testing.assert_allclose(r.start_speed, np.linalg.norm(r.v_start, axis=1))
        for m in range(env.n_agents):
            u, w = r.v_start[m], r.q_tgt[m] - r.q_start[m]
            expect = 1.0 if min(np.linalg.norm(u), np.linalg.norm(w)) < 1e-9 else u @ w / np.linalg.norm(u) / np.linalg.norm(w)
            assert r.cos_theta_v[m] == pytest.approx(expect, abs=1e-12)
            for i in range(env.n_agents):
                want = np.inf if i == m else np.linalg.norm(r.q_act[m] - r.q_act[i])
                assert r.pair_distance[m, i] == pytest.approx(want)
            for k in range(cfg.n_ues):
                assert r.distance[m, k] == pytest.approx(np.linalg.norm(r.q_act[m] - r.ue_pos[k]))
        bd = r.boundary_distance
        np.testing.assert_allclose(bd[:, 0] + bd[:, 1], high[0] - low[0])
        np.testing.assert_allclose(bd[:, [0, 2, 4]], r.q_act - low)
        np.testing.assert_allclose(r.p_dl, r.rho * cfg.radio.max_power)
        np.testing.assert_allclose(r.tx_power, r.p_dl.sum(axis=1))
        assert np.all(r.tx_power <= cfg.radio.max_power)
        np.testing.assert_allclose(r.se, cfg.radio.prelog * np.log2(1.0 + r.sinr))
        np.testing.assert_allclose(r.sinr, r.signal / (r.total_interference + r.noise_power))
        assert np.all(r.total_interference >= r.interference)
        assert r.se_mean == pytest.approx(r.se.mean()) == pytest.approx(info["S_dl"])
        assert r.noise_power == cfg.radio.noise_power and r.d_min == cfg.min_separation
        assert r.max_speed == cfg.flight.max_speed_xy and r.n_slots == cfg.episode_length
        np.testing.assert_array_equal(r.region_low, low)
        np.testing.assert_array_equal(r.region_high, high)
        np.testing.assert_allclose(reward, r.se_mean - r.per)  # the injected reward's total, per agent
        np.testing.assert_array_equal(info["per"], r.per)
        prev_x = x.copy()


def test_episode_metrics_and_record():
    env = UavCellFreeEnv(small_config(), motion="fm", reward=MeanSeReward(), keep_records=True)
    _, _, recs = run_episode(env, seed=6)
    metrics = env.episode_metrics()
    w = env.config.se_window
    assert metrics["S_ep"] == pytest.approx(np.mean([r.se_mean for r in recs[-w:]]))
    assert metrics["PER_ep"] == pytest.approx(np.mean([r.per for r in recs]))
    ep = env.episode_record()
    assert isinstance(ep, EpisodeRecord) and len(ep) == env.config.episode_length
    assert ep.meta["motion"] == "fm" and ep.meta["S_ep"] == pytest.approx(metrics["S_ep"])
    np.testing.assert_array_equal(ep.step(3).q_act, recs[3].q_act)
    env.reset_arrays(seed=1)
    with pytest.raises(RuntimeError, match="no slot"):
        env.episode_metrics()


def test_running_metrics_before_the_last_slot():
    env = make_env("im")
    env.reset_arrays(seed=0)
    se = []
    for _ in range(2):
        _, _, _, info = env.step_arrays(np.zeros((env.n_agents, env.action_dim)))
        se.append(info["S_dl"])
    assert env.episode_metrics() == {"S_ep": pytest.approx(np.mean(se)), "PER_ep": 0.0}


# ---------------------------------------------------------------------------------------------- reset
def test_initial_state_follows_design():
    cfg = small_config(n_uavs=6)
    env = UavCellFreeEnv(cfg, motion="fm", reward=MeanSeReward())
    low, high = np.array(cfg.region_low), np.array(cfg.region_high)
    speeds = []
    for seed in range(20):
        env.reset_arrays(seed=seed)
        x = env.flight_state.x
        q, v = x[:, 0:3], x[:, 3:6]
        assert np.all(q >= low) and np.all(q <= high)
        d = np.linalg.norm(q[:, None] - q[None], axis=2) + np.diag(np.full(6, np.inf))
        assert d.min() >= cfg.min_separation
        assert np.all(v[:, 2] == 0.0) and np.all(x[:, 6:8] == 0.0) and np.all(x[:, 9:12] == 0.0)
        np.testing.assert_allclose(env.flight_state.rotor, cfg.flight.hover_rotor_speed)
        ue = env.ue_positions
        assert ue.shape == (cfg.n_ues, 3) and np.all(ue[:, 2] == cfg.radio.ue_height)
        assert np.all(ue[:, :2] >= 0) and np.all(ue[:, :2] <= cfg.area_size)
        speeds.append(np.linalg.norm(v, axis=1))
    speeds = np.concatenate(speeds)
    assert speeds.max() <= cfg.max_initial_speed and speeds.min() > 0.0
    assert 0.35 * cfg.max_initial_speed < speeds.mean() < 0.65 * cfg.max_initial_speed  # U(0, v0)


def test_reset_options_fix_the_layout():
    env = make_env("fm")
    cfg = env.config
    ue = np.random.default_rng(0).uniform(0, 1000, (cfg.n_ues, 2))
    q0 = np.array([[250, 250, 100], [750, 250, 100], [250, 750, 100], [750, 750, 100.0]])
    v0 = np.array([[1.0, 0, 0], [0, 2.0, 0], [0, 0, 0.5], [0, 0, 0]])
    env.reset_arrays(seed=1, options={"ue_positions": ue, "uav_positions": q0, "uav_velocities": v0})
    np.testing.assert_array_equal(env.ue_positions[:, :2], ue)
    np.testing.assert_array_equal(env.uav_positions, q0)
    np.testing.assert_array_equal(env.flight_state.velocity, v0)
    # the fixed layout is the sanity anchor of docs/design.md: rho = 1/K gives average SE near 2.45
    env_im = UavCellFreeEnv(dataclasses.replace(cfg, radio=RadioParams(realizations=400)), "im", MeanSeReward())
    env_im.reset_arrays(seed=1, options={"ue_positions": ue, "uav_positions": q0})
    from lere.env.actions import power_to_action
    a = np.concatenate([np.zeros((4, 3)), power_to_action(np.full((4, cfg.n_ues), 1 / cfg.n_ues), cfg)], axis=1)
    _, _, _, info = env_im.step_arrays(a)
    np.testing.assert_allclose(info["record"].rho, 1 / cfg.n_ues, rtol=1e-9)
    assert info["S_dl"] == pytest.approx(2.45, abs=0.2)


@pytest.mark.parametrize("options, match", [
    ({"ue_positions": np.zeros((3, 2))}, "ue_positions"),
    ({"ue_positions": np.full((10, 2), 2000.0)}, "ue_positions"),
    ({"uav_positions": np.zeros((4, 3))}, "uav_positions"),
    ({"uav_velocities": np.full((4, 3), np.nan)}, "uav_velocities"),
])
def test_bad_reset_options(options, match):
    with pytest.raises(ValueError, match=match):
        make_env().reset_arrays(seed=0, options=options)


def test_failed_reset_changes_nothing():
    env = make_env("im")
    env.reset_arrays(seed=0)
    env.step_arrays(np.zeros((env.n_agents, env.action_dim)))
    before = (env.episode_seed, env.ue_positions.copy(), env.uav_positions.copy(), env.t)
    with pytest.raises(ValueError, match="uav_positions"):
        env.reset_arrays(seed=1, options={"uav_positions": np.full((4, 3), -5.0)})
    with pytest.raises(ValueError, match="seed"):
        env.reset_arrays(seed=-3)
    assert env.episode_seed == before[0] and env.t == before[3]
    np.testing.assert_array_equal(env.ue_positions, before[1])
    np.testing.assert_array_equal(env.uav_positions, before[2])
    env.step_arrays(np.zeros((env.n_agents, env.action_dim)))  # the episode goes on
    assert env.t == 2


def test_unknown_reset_option_warns():
    with pytest.warns(UserWarning, match="speed"):
        make_env().reset_arrays(seed=0, options={"speed": 1})


def test_placement_impossible_is_reported():
    cfg = small_config(n_uavs=4, area_size=(10.0, 10.0), altitude_range=(50.0, 55.0), min_separation=30.0)
    with pytest.raises(ValueError, match="min_separation"):
        UavCellFreeEnv(cfg, reward=MeanSeReward()).reset_arrays(seed=0)


# ---------------------------------------------------------------------------------------------- observations
def test_observation_blocks_match_the_state():
    env = make_env("fm")
    cfg = env.config
    obs = env.reset_arrays(seed=8)
    blocks = dict(observation_layout(cfg))
    low, high = np.array(cfg.region_low), np.array(cfg.region_high)

    def check(obs, rho, record=None):
        x = env.flight_state.x
        q = x[:, 0:3]
        np.testing.assert_allclose(obs[:, blocks["position"]], (q - low) / (high - low), rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(obs[:, blocks["velocity"]], x[:, 3:6] / cfg.flight.max_speed_xy, atol=1e-6)
        att = obs[:, blocks["attitude"]] * np.pi
        np.testing.assert_allclose(np.cos(att), np.cos(x[:, 6:9]), atol=1e-6)
        np.testing.assert_allclose(np.sin(att), np.sin(x[:, 6:9]), atol=1e-6)
        assert np.all(np.abs(att) <= np.pi + 1e-6)
        # per-UE blocks: each agent lists the UEs strongest beta_mk first
        order = np.argsort(-env.beta, axis=1)
        np.testing.assert_array_equal(env.ue_order, order)

        def ranked(values):
            return np.take_along_axis(np.broadcast_to(values, (cfg.n_uavs, cfg.n_ues)), order, axis=1)

        np.testing.assert_allclose(obs[:, blocks["last_rho"]], cfg.n_ues * ranked(rho), rtol=1e-6)
        gain = obs[:, blocks["ue_gain"]]
        np.testing.assert_allclose(gain, (10 * np.log10(ranked(env.beta)) + 100) / 20, rtol=1e-5, atol=1e-6)
        assert np.all(np.diff(gain, axis=1) <= 0.0)
        rel = obs[:, blocks["ue_rel"]].reshape(cfg.n_uavs, cfg.n_ues, 3)
        ue = order[1, 2]  # agent 1's third-strongest UE
        np.testing.assert_allclose(rel[1, 2, 0], (env.ue_positions[ue, 0] - q[1, 0]) / cfg.area_size[0], rtol=1e-5)
        nbr = obs[:, blocks["nbr_rel"]].reshape(cfg.n_uavs, cfg.n_uavs - 1, 3)
        # agent 2's neighbours are 0, 1, 3: the second one is UAV 1
        np.testing.assert_allclose(nbr[2, 1, 1], (q[1, 1] - q[2, 1]) / cfg.area_size[1], rtol=1e-5, atol=1e-7)
        ov = obs[:, blocks["nbr_overlap"]]
        assert np.all((ov >= 0) & (ov <= 1 + 1e-6))
        np.testing.assert_allclose(ov[0, 0], ov[1, 0], rtol=1e-5)  # overlap(0,1) == overlap(1,0)
        if record is not None:
            np.testing.assert_allclose(obs[:, blocks["ue_se"]], ranked(record.se / 5), rtol=1e-5)
        assert obs.dtype == np.float32 and np.all(np.isfinite(obs)) and np.abs(obs).max() < 10.0

    check(obs, np.full((cfg.n_uavs, cfg.n_ues), 1 / cfg.n_ues))
    np.testing.assert_array_equal(env.state(), obs.reshape(-1))
    rng = np.random.default_rng(0)
    for _ in range(3):
        obs, _, _, info = env.step_arrays(rng.uniform(-1, 1, (env.n_agents, env.action_dim)))
        check(obs, info["record"].rho, info["record"])
        np.testing.assert_array_equal(env.state(), obs.reshape(-1))


def test_single_uav_has_no_neighbour_block():
    env = UavCellFreeEnv(small_config(n_uavs=1), motion="im", reward=MeanSeReward())
    obs = env.reset_arrays(seed=0)
    assert obs.shape == (1, 18 + 7 * env.config.n_ues)
    _, r, _, _ = env.step_arrays(np.zeros((1, env.action_dim)))
    assert r.shape == (1,)


# ---------------------------------------------------------------------------------------------- actions
def test_out_of_range_actions_are_clipped():
    env_a, env_b = make_env("fm"), make_env("fm")
    env_a.reset_arrays(seed=3)
    env_b.reset_arrays(seed=3)
    a = np.random.default_rng(2).uniform(-1, 1, (env_a.n_agents, env_a.action_dim))
    big = a * 5.0
    _, ra, _, ia = env_a.step_arrays(big)
    _, rb, _, ib = env_b.step_arrays(np.clip(big, -1, 1))
    np.testing.assert_array_equal(ra, rb)
    np.testing.assert_array_equal(ia["record"].q_act, ib["record"].q_act)


@pytest.mark.parametrize("bad, match", [
    (lambda a: a.__setitem__((2, 4), np.nan) or a, "uav_2"),
    (lambda a: a.__setitem__((0, 0), np.inf) or a, "uav_0"),
    (lambda a: a[:, :-1], "shape"),
    (lambda a: a[:-1], "shape"),
])
def test_bad_array_actions(bad, match):
    env = make_env()
    env.reset_arrays(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step_arrays(bad(np.zeros((env.n_agents, env.action_dim))))


def test_bad_dict_actions_name_the_agent():
    env = make_env()
    env.reset(seed=0)
    good = {a: np.zeros(env.action_dim) for a in env.agents}
    with pytest.raises(ValueError, match="uav_3"):
        env.step({a: v for a, v in good.items() if a != "uav_3"})
    with pytest.raises(ValueError, match="uav_9"):
        env.step({**good, "uav_9": np.zeros(env.action_dim)})
    bad = dict(good, uav_1=np.full(env.action_dim, np.nan))
    with pytest.raises(ValueError, match="uav_1"):
        env.step(bad)
    with pytest.raises(ValueError, match="uav_2"):
        env.step(dict(good, uav_2=np.zeros(env.action_dim + 1)))
    with pytest.raises(ValueError, match="dict"):
        env.step(np.zeros((env.n_agents, env.action_dim)))
    env.step(good)  # the failed calls changed nothing


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="motion"):
        UavCellFreeEnv(small_config(), motion="teleport", reward=MeanSeReward())
    with pytest.raises(ValueError, match="realizations"):
        UavCellFreeEnv(small_config(), reward=MeanSeReward(), realizations=0)
    with pytest.raises(ValueError, match="config"):
        UavCellFreeEnv({"n_uavs": 4}, reward=MeanSeReward())
    with pytest.raises(ValueError, match="evaluate"):
        UavCellFreeEnv(small_config(), reward=lambda r: 0.0)
    with pytest.raises(ValueError, match="seed"):
        make_env().reset_arrays(seed=-1)


def test_bad_reward_output_is_reported():
    class Broken:
        name = "broken"

        def evaluate(self, record):
            return SimpleNamespace(total=np.array([np.nan] * record.n_uavs))

    env = UavCellFreeEnv(small_config(), motion="im", reward=Broken())
    env.reset_arrays(seed=0)
    with pytest.raises(ValueError, match="broken"):
        env.step_arrays(np.zeros((env.n_agents, env.action_dim)))


def test_fm_step_is_the_flight_module_applied_to_the_target():
    """With disturbances off, the env's FM slot equals a direct execute_fm call from the same state."""
    from lere.flight import execute_fm

    cfg = small_config(flight=FlightParams(disturbance=False))
    env = UavCellFreeEnv(cfg, motion="fm", reward=MeanSeReward())
    q0 = np.array([[100, 100, 80], [300, 100, 80], [100, 300, 80], [300, 300, 80.0]])
    env.reset_arrays(seed=0, options={"uav_positions": q0})
    act = np.zeros((4, env.action_dim))
    act[:, 0] = 1.0  # 50 m east
    for _ in range(2):
        start = env.flight_state
        _, _, _, info = env.step_arrays(act)
        direct, _ = execute_fm(start, info["record"].q_tgt, cfg.flight)
        np.testing.assert_array_equal(info["record"].q_act, direct.position)
        np.testing.assert_array_equal(env.flight_state.rotor, direct.rotor)  # rotors carry over
