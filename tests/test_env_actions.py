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
