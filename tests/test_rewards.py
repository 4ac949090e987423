"""Reward components against hand computations, the named rewards' weights, the hybrid template."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lere.record import EpisodeRecord, StepRecord
from lere.rewards import (
    COMPONENT_NAMES,
    NAMED_REWARDS,
    RewardContext,
    RewardEvaluationError,
    get_reward,
    load_reward,
    synthetic_records,
)
from lere.rewards import components as c

SIGMA2 = 4e-13
LOW = np.array([0.0, 0.0, 50.0])
HIGH = np.array([1000.0, 1000.0, 200.0])


def geometry(q_act: np.ndarray) -> dict[str, np.ndarray]:
    """boundary and pair distances of realized positions, as the record defines them"""
    bd = np.empty((len(q_act), 6))
    bd[:, 0::2] = q_act - LOW
    bd[:, 1::2] = HIGH - q_act
    pair = np.linalg.norm(q_act[:, None] - q_act[None], axis=2)
    np.fill_diagonal(pair, np.inf)
    return {"boundary_distance": bd, "pair_distance": pair}


def base_record(n_uavs: int = 4, n_ues: int = 10, seed: int = 0) -> StepRecord:
    return synthetic_records(3, n_uavs=n_uavs, n_ues=n_ues, seed=seed)[2]


def with_fields(rec: StepRecord, **fields: object) -> StepRecord:
    return dataclasses.replace(rec, **fields)


# ---------------------------------------------------------------------------------------------
# components by hand
# ---------------------------------------------------------------------------------------------
def test_se_mean_and_interference_penalty_by_hand() -> None:
    rec = with_fields(base_record(2, 2), se=np.array([2.0, 4.0]), noise_power=SIGMA2,
                      interference=np.array([9.0, 99.0]) * SIGMA2,
                      total_interference=np.array([99.0, 999.0]) * SIGMA2)
    assert c.se_mean(rec) == 3.0
    # log10(1 + 9) = 1, log10(1 + 99) = 2
    assert c.interference_penalty(rec) == pytest.approx(1.5, rel=1e-12)
    assert c.effective_interference_penalty(rec) == pytest.approx(2.5, rel=1e-12)
    assert c.effective_interference_mean(rec) == pytest.approx(549.0 * SIGMA2)


def test_chi_and_local_se_share_by_hand() -> None:
    # p_mk beta_mk: UE0 hears UAV0 with 1 unit and UAV1 with 3, UE1 only UAV0
    p_dl = np.array([[0.1, 0.1], [0.3, 0.0]])
    beta = np.full((2, 2), 1e-9)
    rec = with_fields(base_record(2, 2), p_dl=p_dl, beta=beta, se=np.array([2.0, 4.0]), noise_power=SIGMA2)
    np.testing.assert_allclose(c.chi(rec), [[0.25, 1.0], [0.75, 0.0]], rtol=1e-9)
    # B_0 = (0.25*2 + 1*4)/6, B_1 = (0.75*2)/6
    np.testing.assert_allclose(c.local_se_share(rec), [0.75, 0.25], rtol=1e-9)


def test_flight_penalties_by_hand() -> None:
    rec = with_fields(base_record(2, 2), per=np.array([0.2, 0.5]), speed=np.array([6.0, 0.0]),
                      cos_theta_v=np.array([0.0, 1.0]), max_speed=12.0,
                      p_dl=np.array([[0.1, 0.1], [0.3, 0.0]]), beta=np.full((2, 2), 1e-9),
                      se=np.array([2.0, 4.0]), noise_power=SIGMA2)
    np.testing.assert_array_equal(c.per_penalty(rec), [0.2, 0.5])
    # 0.2 (1 + 1 * 6/12 + 0.5 (1 - 0)) = 0.4 and 0.5 (1 + 0 + 0)
    p_cf = c.coupled_flight_penalty(rec)
    np.testing.assert_allclose(p_cf, [0.4, 0.5], rtol=1e-12)
    np.testing.assert_allclose(c.coupled_flight_penalty(rec, eta_v=0.0, eta_theta=0.0), [0.2, 0.5])
    np.testing.assert_allclose(c.exec_se_share(rec), [0.75 * math.exp(-2 * 0.4), 0.25 * math.exp(-1.0)],
                               rtol=1e-9)
    np.testing.assert_allclose(c.exec_se_share(rec, eta_f=0.0), c.local_se_share(rec))


def test_boundary_and_barrier_by_hand() -> None:
    q = np.array([[500.0, 500.0, 125.0],     # deep inside
                  [25.0, 500.0, 125.0],      # halfway into the 50 m x band: (1 - 0.5)^2
                  [500.0, 0.5, 196.25],      # 0.5 m from y = 0 face, halfway into the 7.5 m z band
                  [-50.0, 500.0, 125.0]])    # 50 m outside x = 0: (1 + 1)^2
    rec = with_fields(base_record(4, 3), q_act=q, region_low=LOW, region_high=HIGH, **geometry(q))
    np.testing.assert_allclose(c.barrier_penalty(rec), [0.0, 0.25, (1 - 0.5 / 50) ** 2 + 0.25, 4.0], rtol=1e-12)
    np.testing.assert_array_equal(c.boundary_penalty(rec), [0.0, 0.0, 1.0, 1.0])
    np.testing.assert_array_equal(c.boundary_penalty(rec, margin=30.0), [0.0, 1.0, 1.0, 1.0])


def test_collisions_by_hand() -> None:
    q = np.array([[100.0, 100.0, 100.0], [110.0, 100.0, 100.0], [130.0, 100.0, 100.0],
                  [500.0, 500.0, 100.0]])
    rec = with_fields(base_record(4, 3), q_act=q, d_min=20.0, **geometry(q))
    # d01 = 10 -> 2 - 0.5 each; d12 = 20 is exactly d_min, not a violation; d02 = 30
    np.testing.assert_allclose(c.collision_penalty(rec), [1.5, 1.5, 0.0, 0.0])
    np.testing.assert_array_equal(c.collision_indicator(rec), [1.0, 1.0, 0.0, 0.0])


def test_channel_gain_and_position_error_by_hand() -> None:
    beta = np.array([[1e-9, 3e-9], [2e-9, 2e-9]])
    rec = with_fields(base_record(2, 2), beta=beta, noise_power=SIGMA2, position_error=np.array([5.0, 30.0]))
    assert c.beta_bar(rec) == pytest.approx(2e-9)
    assert c.channel_gain_incentive(rec) == pytest.approx(math.log10(1 + 2e-9 / SIGMA2))
    np.testing.assert_allclose(c.position_error_penalty(rec), [0.5, 3.0])


# ---------------------------------------------------------------------------------------------
# invariants on physically consistent records
# ---------------------------------------------------------------------------------------------
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n_uavs=st.integers(2, 6), n_ues=st.integers(1, 12))
def test_component_invariants(seed: int, n_uavs: int, n_ues: int) -> None:
    for rec in synthetic_records(4, n_uavs=n_uavs, n_ues=n_ues, seed=seed):
        chi = c.chi(rec)
        served = (rec.p_dl * rec.beta).sum(axis=0) > 0
        np.testing.assert_allclose(chi.sum(axis=0)[served], 1.0, rtol=1e-6)  # eps is a 1e-12 sigma^2 guard
        share = c.local_se_share(rec)
        assert np.all(share >= 0) and share.sum() <= 1.0 + 1e-9
        assert np.all(c.exec_se_share(rec) <= share + 1e-15)
        for f in (c.per_penalty, c.coupled_flight_penalty, c.boundary_penalty, c.barrier_penalty,
                  c.collision_penalty, c.collision_indicator, c.position_error_penalty):
            v = f(rec)
            assert v.shape == (n_uavs,) and np.all(v >= 0) and np.all(np.isfinite(v))
        assert np.all(c.coupled_flight_penalty(rec) >= rec.per - 1e-15)
        # the barrier is zero exactly where every face is farther than its band width
        width = np.repeat((rec.region_high - rec.region_low) * 0.05, 2)
        interior = np.all(rec.boundary_distance >= width, axis=1)
        np.testing.assert_array_equal(c.barrier_penalty(rec)[interior], 0.0)
        assert np.all(c.barrier_penalty(rec)[~interior] > 0)
        assert c.interference_penalty(rec) <= c.effective_interference_penalty(rec) + 1e-12


def test_synthetic_records_are_consistent() -> None:
    recs = synthetic_records(6, seed=3)
    assert [r.t for r in recs] == list(range(6))
    for r in recs:
        np.testing.assert_allclose(r.position_error, np.linalg.norm(r.q_act - r.q_tgt, axis=1))
        np.testing.assert_allclose(r.per, r.position_error / np.maximum(r.displacement, 1.0))
        np.testing.assert_allclose(r.se_mean, r.se.mean())
        np.testing.assert_allclose(r.sinr, r.signal / (r.total_interference + r.noise_power))
        assert np.all(r.total_interference >= r.interference)
        assert np.all(r.rho.sum(axis=1) <= 1 + 1e-12)
        assert np.all((r.q_tgt >= r.region_low) & (r.q_tgt <= r.region_high))
    for a, b in zip(recs, recs[1:]):
        np.testing.assert_array_equal(b.q_start, a.q_act)
    assert synthetic_records(2, seed=1)[1].se.tolist() == synthetic_records(2, seed=1)[1].se.tolist()
    with pytest.raises(ValueError, match="n_uavs"):
        synthetic_records(2, n_uavs=1)
    with pytest.raises(ValueError, match="n must be"):
        synthetic_records(0)


# ---------------------------------------------------------------------------------------------
# named rewards
# ---------------------------------------------------------------------------------------------
PAPER_WEIGHTS = {  # Table "Hybrid Reward Evolution" and Section VIII-B
    "lere_r0": ({"S_dl": 1.3}, {"P_bou": -0.5, "P_F": -0.7, "P_c": -1.0}),
    "lere_r1": ({"S_dl": 2.0, "P_interf": -0.85}, {"B_L_SE": 1.2, "P_bou": -1.3, "P_F": -1.0, "P_c": -1.0}),
    "lere_r2": ({"S_dl": 1.8, "P_interf": -0.7}, {"B_exec_SE": 1.1, "P_bar": -2.0, "P_C_F": -1.5, "P_c": -0.8}),
    "lere_r3": ({"S_dl": 1.3, "P_interf": -1.5}, {"B_exec_SE": 1.1, "P_bar": -2.0, "P_C_F": -2.0, "P_c": -1.0}),
    "lere_opt": ({"S_dl": 1.8, "P_interf": -0.7},
                 {"B_exec_SE": 1.1, "P_bar": -2.0, "P_C_F": -1.5, "P_c": -0.8}),
    "only_global": ({"S_dl": 1.8, "P_interf": -0.7}, {}),
    "only_local": ({}, {"B_exec_SE": 1.1, "P_bar": -2.0, "P_C_F": -1.5, "P_c": -0.8}),
    "human": ({"S_dl": 1.0}, {"P_col_H": -1.0, "P_pos_err": -0.5}),
    "eureka": ({"S_dl": 1.0, "beta_bar": 0.2, "I_dl": -0.3}, {"P_col_H": -1.0, "P_pos_err": -0.5, "P_bou": -1.0}),
}
# the component each term name stands for (independent of the reward texts)
TERM_FUNCTIONS = {
    "S_dl": c.se_mean, "P_interf": c.interference_penalty, "beta_bar": c.channel_gain_incentive,
    "I_dl": c.effective_interference_penalty, "B_L_SE": c.local_se_share, "B_exec_SE": c.exec_se_share,
    "P_bou": c.boundary_penalty, "P_bar": c.barrier_penalty, "P_F": c.per_penalty,
    "P_C_F": c.coupled_flight_penalty, "P_c": c.collision_penalty, "P_col_H": c.collision_indicator,
    "P_pos_err": c.position_error_penalty,
}


def test_named_reward_set() -> None:
    assert set(NAMED_REWARDS) == set(PAPER_WEIGHTS)
    assert NAMED_REWARDS["lere_opt"] == NAMED_REWARDS["lere_r2"]
    with pytest.raises(ValueError, match="valid names: .*lere_opt"):
        get_reward("lere_r9")


@pytest.mark.parametrize("name", sorted(PAPER_WEIGHTS))
def test_named_reward_weights_and_values(name: str) -> None:
    reward = get_reward(name)
    wg, wl = PAPER_WEIGHTS[name]
    assert dict(reward.weights["global"]) == wg
    assert dict(reward.weights["local"]) == wl
    assert reward.name == name and reward.source == NAMED_REWARDS[name]
    for rec in synthetic_records(5, seed=11):
        out = reward.evaluate(rec)
        expected = sum(w * TERM_FUNCTIONS[k](rec) for k, w in wg.items()) + sum(
            w * TERM_FUNCTIONS[k](rec) for k, w in wl.items())
        np.testing.assert_allclose(out.total, np.broadcast_to(expected, (rec.n_uavs,)), rtol=1e-12, atol=1e-12)
        for k in wg:
            assert out.global_terms[k] == pytest.approx(TERM_FUNCTIONS[k](rec), rel=1e-12)
        for k in wl:
            np.testing.assert_allclose(out.local_terms[k], TERM_FUNCTIONS[k](rec), rtol=1e-12)


def test_ablations_split_r_opt() -> None:
    opt, g, loc = get_reward("lere_opt"), get_reward("only_global"), get_reward("only_local")
    for rec in synthetic_records(4, seed=5):
        np.testing.assert_allclose(opt.evaluate(rec).total, g.evaluate(rec).total + loc.evaluate(rec).total,
                                   rtol=1e-12)
        assert np.ptp(g.evaluate(rec).total) == 0.0  # a global-only reward is the same for every agent


def test_paper_trends_of_r_opt() -> None:
    """More position error or more speed lowers the reward of that UAV only; more SE raises everyone's."""
    reward = get_reward("lere_opt")
    rec = base_record()
    r0 = reward.evaluate(rec).total
    worse = with_fields(rec, per=rec.per + np.array([0.3, 0, 0, 0]))
    r1 = reward.evaluate(worse).total
    assert r1[0] < r0[0] and np.allclose(r1[1:], r0[1:])
    faster = with_fields(rec, speed=rec.speed + np.array([0, 5.0, 0, 0]), per=np.maximum(rec.per, 0.1))
    base = reward.evaluate(with_fields(rec, per=np.maximum(rec.per, 0.1))).total
    assert reward.evaluate(faster).total[1] < base[1]
    better = with_fields(rec, se=rec.se * 1.2, se_mean=float(rec.se.mean() * 1.2))
    assert np.all(reward.evaluate(better).total > r0 - 1e-9)


# ---------------------------------------------------------------------------------------------
# hybrid template, context, episodes
# ---------------------------------------------------------------------------------------------
def test_context_is_read_only_and_complete() -> None:
    rec = base_record()
    ctx = RewardContext.from_record(rec)
    assert ctx.M == 4 and ctx.K == 10
    for f in dataclasses.fields(StepRecord):
        assert getattr(ctx, f.name) is getattr(rec, f.name)
    with pytest.raises(AttributeError):
        ctx.se = np.zeros(10)
    with pytest.raises(AttributeError):
        ctx.c.se_mean = 1.0
    with pytest.raises(ValueError):
        ctx.se[0] = 1.0
    for name in COMPONENT_NAMES:
        value = getattr(ctx.c, name)
        if isinstance(value, np.ndarray):
            assert not value.flags.writeable
    assert ctx.c.exec_se_share is ctx.c.exec_se_share  # cached per step
    with pytest.raises(ValueError, match="record must be a StepRecord"):
        RewardContext.from_record({"se": 1})


def test_breakdown_and_episode_scoring() -> None:
    reward = get_reward("lere_r1")
    steps = synthetic_records(7, seed=2)
    episode = EpisodeRecord.from_steps(steps, meta={"policy": "synthetic"})
    scores = reward.score_episode(episode)
    assert scores.rewards.shape == (7, 4)
    for t, rec in enumerate(steps):
        out = reward.evaluate(rec)
        np.testing.assert_allclose(scores.rewards[t], out.total, rtol=1e-12)
        for k, v in out.global_terms.items():
            assert scores.global_terms[k][t] == pytest.approx(v, rel=1e-12)
        for k, v in out.local_terms.items():
            np.testing.assert_allclose(scores.local_terms[k][t], v, rtol=1e-12)
        assert out.global_total == pytest.approx(2.0 * out.global_terms["S_dl"] - 0.85 * out.global_terms["P_interf"])
    # Eq. (RLAC): G = 1/M sum_m sum_t r_m[t]
    g = sum(reward.evaluate(r).total.sum() for r in steps) / 4
    assert reward.episode_return(episode) == pytest.approx(g, rel=1e-12)
    with pytest.raises(ValueError, match="EpisodeRecord"):
        reward.score_episode(steps)


def test_episode_round_trip_scores_the_same(tmp_path) -> None:
    reward = get_reward("eureka")
    episode = EpisodeRecord.from_steps(synthetic_records(4, seed=9))
    episode.save(tmp_path / "ep.npz")
    loaded = EpisodeRecord.load(tmp_path / "ep.npz")
    np.testing.assert_array_equal(reward.score_episode(loaded).rewards, reward.score_episode(episode).rewards)


def test_evaluate_reports_bad_values_on_unseen_records() -> None:
    code = '''
import numpy as np
WEIGHTS = {"global": {"inv": 1.0}, "local": {}}

def global_terms(ctx):
    return {"inv": 1.0 / (ctx.se_mean - 100.0) if ctx.se_mean < 50 else math_free_nan(ctx)}

def math_free_nan(ctx):
    return float("nan")

def local_terms(ctx):
    return {}
'''
    reward = load_reward(code, name="fragile")
    rec = with_fields(base_record(), se_mean=60.0)
    with pytest.raises(RewardEvaluationError, match="'inv' is not finite"):
        reward.evaluate(rec)


def test_reward_pickles_for_worker_processes() -> None:
    import pickle

    reward = get_reward("lere_r3")
    back = pickle.loads(pickle.dumps(reward))
    assert back.name == "lere_r3" and back.source == reward.source and back.weights == reward.weights
    rec = base_record(seed=6)
    np.testing.assert_array_equal(back.evaluate(rec).total, reward.evaluate(rec).total)


def test_describe_context_lists_every_name() -> None:
    from lere.rewards import describe_context

    text = describe_context()
    for f in dataclasses.fields(StepRecord):
        assert f"- ctx.{f.name}: " in text
        assert f"- ctx.{f.name}: \n" not in text  # every field has its docstring
    for name in COMPONENT_NAMES:
        assert f"- ctx.c.{name}: " in text
    assert "eta_F = 2.0" in text
