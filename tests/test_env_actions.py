"""The action mapping: power budget exact for any action, targets in Q, the inverse exact where reachable."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from lere.config import RadioParams, ScenarioConfig
from lere.env import UavCellFreeEnv
from lere.env.actions import map_position, map_power, position_to_action, power_to_action, reachable_power_ratio

CFG = ScenarioConfig()
unit = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 6), st.integers(1, 64)), elements=unit),
       st.floats(0.1, 40.0))
def test_power_budget_holds_exactly(a, gain):
    cfg = ScenarioConfig(power_action_gain=gain)
    rho = map_power(a, cfg)
    assert np.all(rho >= 0.0) and np.all(rho <= 1.0)
    assert np.all(rho.sum(axis=1) <= 1.0)  # Eq. (P1e), no tolerance


def test_power_closed_form_and_ratio():
    a = np.array([[1.0, -1.0, 0.0]])
    s = 1.0 / (1.0 + np.exp(-5.0 * a))
    np.testing.assert_allclose(map_power(a, CFG), s / s.sum(), rtol=1e-13)
    low = np.array([[-1.0, -1.0]])
    np.testing.assert_allclose(map_power(low, CFG), 1.0 / (1.0 + np.exp(5.0)))  # sum < 1: not rescaled
    assert map_power(a, CFG)[0, 0] / map_power(a, CFG)[0, 1] == pytest.approx(reachable_power_ratio(CFG))
    assert reachable_power_ratio(CFG) == pytest.approx(np.exp(5.0))


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 20), st.floats(0.0, 1.0), st.integers(0, 2**31))
def test_power_inverse_exact_where_reachable(k, spread, seed):
    rng = np.random.default_rng(seed)
    # log-ratios within the reachable e^c span; full budget
    logs = rng.uniform(0.0, spread * (CFG.power_action_gain - 1e-6), size=(3, k))
    rho = np.exp(logs) / np.exp(logs).sum(axis=1, keepdims=True)
    if k == 1:
        rho = np.full((3, 1), 0.9)  # a lone UE: any share up to sigmoid(c) is reachable
    a = power_to_action(rho, CFG)
    assert np.all(np.abs(a) <= 1.0)
    np.testing.assert_allclose(map_power(a, CFG), rho, rtol=1e-9, atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 12), st.integers(0, 2**31))
def test_power_in_agent_order_addresses_the_permuted_ues(k, seed):
    """Entry j of agent m's power action is for UE order[m, j]: map_power with an order equals the
    index-order map with the actions scattered, and power_to_action inverts it with the same order."""
    rng = np.random.default_rng(seed)
    order = np.stack([rng.permutation(k) for _ in range(3)])
    a = rng.uniform(-1.0, 1.0, (3, k))
    scattered = np.empty_like(a)
    for m in range(3):
        scattered[m, order[m]] = a[m]
    np.testing.assert_allclose(map_power(a, CFG, order), map_power(scattered, CFG), rtol=1e-14, atol=1e-300)
    rho = map_power(scattered, CFG)
    np.testing.assert_allclose(map_power(power_to_action(rho, CFG, order), CFG, order), rho, rtol=1e-9, atol=1e-15)


def test_power_order_must_be_permutations():
    a = np.zeros((2, 3))
    with pytest.raises(ValueError, match="permutations"):
        map_power(a, CFG, np.array([[0, 1, 1], [0, 1, 2]]))
    with pytest.raises(ValueError, match="permutations"):
        power_to_action(np.full((2, 3), 0.2), CFG, np.array([[0, 1, 2]]))


def test_observations_do_not_depend_on_ue_labels():
    """Relabelling the UEs of a layout leaves every agent's gain-ordered observation unchanged (the
    deterministic blocks), and the same actions then give the same power to the same physical UEs."""
    from lere.env.observation import observation_layout

    cfg = ScenarioConfig(radio=RadioParams(realizations=8))
    blocks = dict(observation_layout(cfg))
    ues = np.random.default_rng(3).uniform(0.0, 1000.0, (cfg.n_ues, 2))
    perm = np.random.default_rng(4).permutation(cfg.n_ues)
    envs = [UavCellFreeEnv(cfg, motion="im") for _ in range(2)]
    obs = [env.reset_arrays(seed=1, options={"ue_positions": layout}) for env, layout in zip(envs, (ues, ues[perm]))]
    for name in ("last_rho", "ue_rel", "ue_gain", "position", "nbr_rel", "nbr_overlap"):
        np.testing.assert_array_equal(obs[0][:, blocks[name]], obs[1][:, blocks[name]], err_msg=name)
    a = np.random.default_rng(5).uniform(-1.0, 1.0, (cfg.n_uavs, 3 + cfg.n_ues))
    rho = [env.step_arrays(a)[3]["record"].rho for env in envs]
    np.testing.assert_allclose(rho[1], rho[0][:, perm], rtol=1e-12)


def test_index_order_keeps_ue_labels():
    cfg = ScenarioConfig(ue_order="index", radio=RadioParams(realizations=8))
    env = UavCellFreeEnv(cfg, motion="im")
    env.reset_arrays(seed=0)
    np.testing.assert_array_equal(env.ue_order, np.broadcast_to(np.arange(cfg.n_ues), (cfg.n_uavs, cfg.n_ues)))


def test_power_inverse_clips_unreachable_ratios():
    rho = np.array([[0.999, 0.001]])  # ratio 999 > e^5
    a = power_to_action(rho, CFG)
    back = map_power(a, CFG)
    assert back[0, 0] / back[0, 1] == pytest.approx(np.exp(5.0))
    assert back.sum() <= 1.0
    with pytest.raises(ValueError, match="sum"):
        power_to_action(np.array([[0.7, 0.7]]), CFG)
    with pytest.raises(ValueError, match="non-negative"):
        power_to_action(np.array([[-0.1, 0.5]]), CFG)


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, (5, 3), elements=unit),
       arrays(np.float64, (5, 3), elements=st.floats(-50.0, 1100.0, allow_nan=False)))
def test_targets_inside_region_and_inverse(a, q):
    low, high = np.array(CFG.region_low), np.array(CFG.region_high)
    tgt = map_position(a, q, CFG)
    assert np.all(tgt >= low) and np.all(tgt <= high)
    inside = np.all((q + a * CFG.max_displacement >= low) & (q + a * CFG.max_displacement <= high), axis=1)
    np.testing.assert_allclose(tgt[inside], (q + a * CFG.max_displacement)[inside])
    back = position_to_action(tgt, q, CFG)
    assert np.all(np.abs(back) <= 1.0)
    np.testing.assert_allclose(map_position(back, q, CFG), tgt, atol=1e-9)


class _SeReward:
    name = "se"

    def evaluate(self, record):
        from types import SimpleNamespace

        return SimpleNamespace(total=np.full(record.n_uavs, record.se_mean), global_terms={}, local_terms={})


_ENV = UavCellFreeEnv(ScenarioConfig(episode_length=50, radio=RadioParams(realizations=5)), motion="im",
                      reward=_SeReward())


@settings(max_examples=25, deadline=None)
@given(arrays(np.float64, (4, 13), elements=st.floats(-3.0, 3.0, allow_nan=False)), st.integers(0, 1000))
def test_env_step_invariants_for_any_finite_action(a, seed):
    """Any finite action (clipped) gives targets in Q, a valid power allocation, finite SE and observations."""
    obs = _ENV.reset_arrays(seed=seed)
    obs, reward, done, info = _ENV.step_arrays(a)
    r = info["record"]
    assert np.all(r.q_tgt >= r.region_low) and np.all(r.q_tgt <= r.region_high)
    assert np.all(r.rho >= 0.0) and np.all(r.rho.sum(axis=1) <= 1.0)
    assert np.all(r.se >= 0.0) and np.all(np.isfinite(r.se)) and np.all(np.isfinite(obs))
    assert not done and reward.shape == (4,)


ABS = ScenarioConfig(position_action="absolute")


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, (5, 3), elements=unit),
       arrays(np.float64, (5, 3), elements=st.floats(-50.0, 1100.0, allow_nan=False)))
def test_absolute_targets_span_q_whatever_the_position_and_invert(a, q):
    low, high = np.array(ABS.region_low), np.array(ABS.region_high)
    tgt = map_position(a, q, ABS)
    np.testing.assert_allclose(tgt, low + (a + 1.0) / 2.0 * (high - low))   # independent of q
    np.testing.assert_allclose(position_to_action(tgt, q + 123.0, ABS), a, atol=1e-12)


def test_absolute_corners_and_centre():
    q = np.zeros((3, 3))
    a = np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(map_position(a, q, ABS), [[0, 0, 50], [1000, 1000, 200], [500, 500, 125]])
    # a goal one slot of displacement could never reach is one absolute command away
    far = np.array([[990.0, 10.0, 190.0]])
    np.testing.assert_allclose(map_position(position_to_action(far, np.zeros((1, 3)), ABS), q[:1], ABS), far)


def test_position_action_choice_is_validated():
    with pytest.raises(ValueError, match="position_action"):
        ScenarioConfig(position_action="relative")


def test_hidden_flight_state_reads_as_hovering_and_keeps_the_rest():
    shown = UavCellFreeEnv(ScenarioConfig(episode_length=3, se_window=2, radio=RadioParams(realizations=4)), motion="fm")
    hidden = UavCellFreeEnv(ScenarioConfig(episode_length=3, se_window=2, radio=RadioParams(realizations=4),
                                           observe_flight_state=False), motion="fm")
    from lere.env.observation import observation_layout

    blocks = dict(observation_layout(shown.config))
    a = np.full((4, 13), 0.7)
    for env in (shown, hidden):
        env.reset_arrays(seed=3)
    for _ in range(2):
        o_shown, *_ = shown.step_arrays(a)
        o_hidden, *_ = hidden.step_arrays(a)
    assert np.abs(o_shown[:, blocks["velocity"]]).max() > 0.05            # the UAVs are moving
    assert np.all(o_hidden[:, blocks["velocity"]] == 0) and np.all(o_hidden[:, blocks["omega"]] == 0)
    np.testing.assert_array_equal(o_hidden[:, blocks["attitude"]][:, :2], 0.0)
    np.testing.assert_array_equal(o_hidden[:, blocks["attitude"]][:, 2], o_shown[:, blocks["attitude"]][:, 2])
    rest = np.ones(o_shown.shape[1], dtype=bool)
    for name in ("velocity", "attitude", "omega"):
        rest[blocks[name]] = False
    np.testing.assert_array_equal(o_hidden[:, rest], o_shown[:, rest])    # same physics, only the view differs
    np.testing.assert_array_equal(hidden.uav_positions, shown.uav_positions)
