"""The action mapping of docs/design.md "Environment": a_m in [-1, 1]^(3+K) -> (q_tgt_m, rho_m).

Position part (first 3 entries), by ``ScenarioConfig.position_action``: ``"displacement"`` (default), a move
from the current realized position, ``q_tgt = clip(q_act + a_q * dq_max, Q)``; ``"absolute"``, a point of Q,
``q_tgt = Q_low + (a_q + 1) / 2 * (Q_high - Q_low)`` (the paper's "mapped to a target position in Q": any
target is one slot's command away). Power part (last K entries), in the agent's UE order
(``order[m, j]`` is the UE that entry j of agent m addresses; see :func:`lere.env.observation.ue_order`):
``rho_mk = sigmoid(c a_mk) / max(1, sum_k sigmoid(c a_mk))`` with ``c = power_action_gain``, so
``sum_k rho_mk <= 1`` (Eq. (P1e)) and ``0 <= rho_mk <= 1`` (Eq. (P1f)). With a in [-1, 1] the
largest reachable ratio between two UEs' powers is sigmoid(c) / sigmoid(-c) = e^c (about 148 for c = 5).

:func:`power_to_action` inverts the power part where the requested allocation is reachable; the
baselines use it to express a power allocation through the same action space as a learned policy.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lere.config import ScenarioConfig

__all__ = ["map_position", "map_power", "power_to_action", "position_to_action", "reachable_power_ratio",
           "check_actions", "check_agent_action"]

# The power denominator is scaled up by this relative amount when the sigmoids sum above one, so that
# the float64 sum of the K ratios never exceeds 1 by rounding (Eq. (P1e) holds exactly, not to 1 ulp).
_SUM_GUARD = 16.0 * np.finfo(np.float64).eps


def _sigmoid(x: np.ndarray) -> np.ndarray:
    # Stable for either sign; |x| <= c here anyway.
    return np.where(x >= 0.0, 1.0 / (1.0 + np.exp(-np.abs(x))), np.exp(-np.abs(x)) / (1.0 + np.exp(-np.abs(x))))


def map_position(a_q: np.ndarray, q_act: np.ndarray, config: ScenarioConfig) -> np.ndarray:
    """Target positions (M,3) from ``a_q`` (M,3) already in [-1, 1]: ``clip(q_act + a_q * dq_max, Q)``
    (displacement) or ``Q_low + (a_q + 1) / 2 * (Q_high - Q_low)`` (absolute)."""
    low = np.asarray(config.region_low, dtype=np.float64)
    high = np.asarray(config.region_high, dtype=np.float64)
    if config.position_action == "absolute":
        return np.clip(low + 0.5 * (np.asarray(a_q, dtype=np.float64) + 1.0) * (high - low), low, high)
    return np.clip(q_act + a_q * np.asarray(config.max_displacement, dtype=np.float64), low, high)


def _check_order(order: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    order = np.asarray(order)
    if order.shape != shape or not np.array_equal(np.sort(order, axis=1), np.broadcast_to(np.arange(shape[1]), shape)):
        raise ValueError(f"order must be an {shape} array whose rows are permutations of 0..{shape[1] - 1}")
    return order


def map_power(a_rho: np.ndarray, config: ScenarioConfig, order: np.ndarray | None = None) -> np.ndarray:
    """Power-allocation ratios rho (M,K), in UE index order, from the power actions (M,K) in [-1, 1];
    rows sum to <= 1. ``order`` (M,K): entry j of agent m's actions is for UE ``order[m, j]``
    (None: UE index order)."""
    s = _sigmoid(config.power_action_gain * np.asarray(a_rho, dtype=np.float64))
    total = s.sum(axis=1, keepdims=True)
    denom = np.where(total > 1.0, total * (1.0 + _SUM_GUARD * s.shape[1]), 1.0)
    rho = s / denom
    if order is None:
        return rho
    out = np.empty_like(rho)
    np.put_along_axis(out, _check_order(order, rho.shape), rho, axis=1)
    return out


def reachable_power_ratio(config: ScenarioConfig) -> float:
    """Largest ratio rho_mk / rho_mk' the power action can express: e^c."""
    return float(np.exp(config.power_action_gain))


def power_to_action(rho: np.ndarray, config: ScenarioConfig, order: np.ndarray | None = None) -> np.ndarray:
    """Power actions (M,K) in [-1, 1] whose :func:`map_power` (with the same ``order``) reproduces
    ``rho`` (UE index order) where reachable; the actions come in ``order`` (None: UE index order).

    Each row of ``rho`` (non-negative, summing to at most 1) is written as ``s / lambda`` with
    ``s_k = sigmoid(c a_k)`` and ``lambda = max(1, sum s)``. For a full-budget row (sum 1) any
    ``lambda >= 1`` works; the largest one keeping ``s`` below sigmoid(c) is chosen, which keeps the
    smallest entries reachable as long as possible. The mapping is exact when
    ``max_k rho_k / min_k rho_k <= e^c`` and ``max_k rho_k <= sigmoid(c)`` (for rows summing to 1;
    rows summing to less than 1 must also have every entry in [sigmoid(-c), sigmoid(c)]); otherwise
    the out-of-range entries are clipped to the nearest reachable sigmoid value.
    """
    rho = np.asarray(rho, dtype=np.float64)
    if rho.ndim != 2 or not np.all(np.isfinite(rho)) or np.any(rho < 0.0):
        raise ValueError(f"rho must be a finite non-negative (M, K) array, got shape {rho.shape}")
    row_sum = rho.sum(axis=1, keepdims=True)
    if np.any(row_sum > 1.0 + 1e-9):
        raise ValueError(f"rho rows must sum to <= 1, got row sums up to {float(row_sum.max())}")
    c = config.power_action_gain
    s_hi = float(_sigmoid(np.array(c)))
    s_lo = float(_sigmoid(np.array(-c)))
    full = np.isclose(row_sum, 1.0, rtol=0.0, atol=1e-12)
    peak = rho.max(axis=1, keepdims=True)
    # Full-budget rows may be scaled by any lambda >= 1 (the mapping divides it back out).
    lam = np.where(full & (peak > 0.0), np.maximum(1.0, s_hi / np.where(peak > 0.0, peak, 1.0)), 1.0)
    s = np.clip(rho * lam, s_lo, s_hi)
    a = np.clip(np.log(s / (1.0 - s)) / c, -1.0, 1.0)
    return a if order is None else np.take_along_axis(a, _check_order(order, a.shape), axis=1)


def position_to_action(q_goal: np.ndarray, q_act: np.ndarray, config: ScenarioConfig) -> np.ndarray:
    """Position actions (M,3) in [-1, 1] steering from ``q_act`` toward ``q_goal``: exact within one dq_max
    (displacement) or for any ``q_goal`` in Q (absolute)."""
    q_goal = np.asarray(q_goal, dtype=np.float64)
    if config.position_action == "absolute":
        low = np.asarray(config.region_low, dtype=np.float64)
        high = np.asarray(config.region_high, dtype=np.float64)
        return np.clip(2.0 * (q_goal - low) / (high - low) - 1.0, -1.0, 1.0)
    step = q_goal - np.asarray(q_act, dtype=np.float64)
    return np.clip(step / np.asarray(config.max_displacement, dtype=np.float64), -1.0, 1.0)


def check_agent_action(agent: str, action: Any, action_dim: int) -> np.ndarray:
    """One agent's action (dict API) as float64 (action_dim,); a wrong shape or NaN/inf raises naming the agent."""
    try:
        arr = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"action of agent {agent} is not numeric: {exc}") from exc
    if arr.shape != (action_dim,):
        raise ValueError(f"action of agent {agent} must have shape ({action_dim},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"action of agent {agent} contains NaN or inf")
    return arr


def check_actions(actions: Any, agents: list[str], action_dim: int) -> np.ndarray:
    """All agents' actions (M, action_dim), clipped to [-1, 1]: out-of-range values are a policy's business
    (e.g. exploration noise); a wrong shape or NaN/inf raises naming the agents."""
    n_agents = len(agents)
    try:
        arr = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"actions must be a numeric array of shape ({n_agents}, {action_dim}): "
                         f"{exc}") from exc
    if arr.shape != (n_agents, action_dim):
        raise ValueError(f"actions must have shape ({n_agents}, {action_dim}) (one row per agent "
                         f"uav_0..uav_{n_agents - 1}), got {arr.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
    if bad.size:
        raise ValueError(f"actions of agent(s) {[agents[i] for i in bad]} contain NaN or inf")
    return np.clip(arr, -1.0, 1.0)
