"""Per-agent observations o_m = [o_self, o_UE, o_nbr] (Section VI-A) and their layout.

Every feature is scaled to O(1). The layout of one agent's vector (M UAVs, K UEs), in order:

==================  =======  =================================================================
block               size     content (normalisation)
==================  =======  =================================================================
``boundary``        6        signed distances of q_m to the faces of Q, ``x-x_lo, x_hi-x, y-y_lo,
                             y_hi-y, z-z_lo, z_hi-z``, each divided by the extent of Q on that axis
                             (negative = outside Q)
``position``        3        (q_m - Q_low) / (Q_high - Q_low), in [0, 1] inside Q
``velocity``        3        v_m / v_max (v_max = FlightParams.max_speed_xy)
``attitude``        3        [roll, pitch, yaw] wrapped to [-pi, pi), / pi (the simulator's yaw is
                             continuous and may leave that interval)
``omega``           3        body rates / pi [1/s]
``last_rho``        K        K * rho_mk of the previous slot (1 = uniform share; uniform at reset)
``ue_rel``          3K       per UE k: (u_k - q_m) / (ax, ay, z_max), interleaved (dx, dy, dz)
``ue_gain``         K        (10 log10 beta_mk + 100) / 20 (about -1..1 over the area)
``ue_interference`` K        log10(1 + I_k / sigma^2) / 5, I_k = total non-noise SINR-denominator
                             power of UE k (``DownlinkTerms.total_interference``), shared by all agents
``ue_se``           K        S_k / 5 (current per-UE SE [bit/s/Hz])
``nbr_rel``         3(M-1)   per other UAV i (ascending index, i != m): (q_i - q_m) / (ax, ay, z_max)
``nbr_overlap``     M-1      weighted Jaccard overlap of the service shares: with
                             s_mk = beta_mk / sum_j beta_jk, overlap_mi = sum_k min(s_mk, s_ik) /
                             sum_k max(s_mk, s_ik), in [0, 1] (1 = same share of the same UEs)
==================  =======  =================================================================

With ``ScenarioConfig.observe_flight_state = False`` the ``velocity``, ``omega`` and the roll and pitch of
``attitude`` read 0, as a hovering UAV's do after an IM slot (the yaw is kept): the flight state is hidden
from the policy, the layout unchanged.

The per-UE blocks (``last_rho``, ``ue_rel``, ``ue_gain``, ``ue_interference``, ``ue_se``) list the UEs in
the agent's own order, :func:`ue_order`: with ``ScenarioConfig.ue_order = "gain"`` (default) the UE with
the strongest large-scale gain beta_mk comes first. UE indices are arbitrary labels redrawn with every
layout, so in index order a network would have to learn the same map for all K! relabellings; in gain
order entry j means "the j-th best-served UE" in every episode, which is what lets a policy generalise
over layouts. The power action uses the same order (:mod:`lere.env.actions`). ``"index"`` keeps UE
index order.

All quantities are those at the end of the previous slot (at reset: the initial state, the channel
statistics at the initial positions and a uniform power allocation rho = 1/K). The global
observation xi of Section VI-B is the concatenation of the M agent vectors.
"""

from __future__ import annotations

import numpy as np

from lere.config import ScenarioConfig

__all__ = ["observation_layout", "observation_dim", "build_observations", "boundary_distances", "ue_order",
           "service_overlap", "GAIN_OFFSET_DB", "GAIN_SCALE_DB", "INTERFERENCE_SCALE", "SE_SCALE"]

GAIN_OFFSET_DB = 100.0
"""beta in dB is shifted by this before scaling (beta ~ -80..-120 dB over the area)"""
GAIN_SCALE_DB = 20.0
"""dB scale of the channel-gain feature"""
INTERFERENCE_SCALE = 5.0
"""decades of I/sigma^2 mapped to one unit"""
SE_SCALE = 5.0
"""bit/s/Hz mapped to one unit"""


def observation_layout(config: ScenarioConfig) -> list[tuple[str, slice]]:
    """``[(block name, slice into the agent's observation)]`` in order; see the module docstring."""
    m, k = config.n_uavs, config.n_ues
    sizes = [("boundary", 6), ("position", 3), ("velocity", 3), ("attitude", 3), ("omega", 3),
             ("last_rho", k), ("ue_rel", 3 * k), ("ue_gain", k), ("ue_interference", k), ("ue_se", k),
             ("nbr_rel", 3 * (m - 1)), ("nbr_overlap", m - 1)]
    out, start = [], 0
    for name, size in sizes:
        out.append((name, slice(start, start + size)))
        start += size
    return out


def observation_dim(config: ScenarioConfig) -> int:
    """O = 18 + 7K + 4(M-1)."""
    return observation_layout(config)[-1][1].stop


def boundary_distances(q: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """(M,6) signed distances to the faces of Q: x-x_lo, x_hi-x, y-y_lo, y_hi-y, z-z_lo, z_hi-z [m]."""
    out = np.empty((q.shape[0], 6))
    out[:, 0::2] = q - low
    out[:, 1::2] = high - q
    return out


def service_overlap(beta: np.ndarray) -> np.ndarray:
    """(M,M) weighted Jaccard overlap of the UAVs' shares s_mk = beta_mk / sum_j beta_jk (diagonal 1)."""
    share = beta / beta.sum(axis=0, keepdims=True)
    lo = np.minimum(share[:, None, :], share[None, :, :]).sum(axis=2)
    hi = np.maximum(share[:, None, :], share[None, :, :]).sum(axis=2)
    return lo / hi


def ue_order(beta: np.ndarray, config: ScenarioConfig) -> np.ndarray:
    """(M,K) per-agent UE order: row m lists UE indices strongest beta_mk first (``config.ue_order =
    "gain"``; ties by index) or 0..K-1 (``"index"``)."""
    beta = np.asarray(beta)
    if config.ue_order == "index":
        return np.broadcast_to(np.arange(beta.shape[1]), beta.shape).copy()
    return np.argsort(-beta, axis=1, kind="stable")


def build_observations(config: ScenarioConfig, x: np.ndarray, last_rho: np.ndarray, ue_pos: np.ndarray,
                       beta: np.ndarray, total_interference: np.ndarray, se: np.ndarray,
                       noise_power: float, order: np.ndarray | None = None) -> np.ndarray:
    """All agents' observations (M, O) float32 from the flight states ``x`` (M,12) and the last slot's radio.

    ``order`` (M,K): the per-agent UE order of the per-UE blocks (None: :func:`ue_order` of ``beta``).
    """
    m, k = config.n_uavs, config.n_ues
    order = ue_order(beta, config) if order is None else np.asarray(order)

    def per_agent(values: np.ndarray) -> np.ndarray:  # (M,K) or (K,) in UE index order -> agent order
        return np.take_along_axis(np.broadcast_to(values, (m, k)), order, axis=1)
    low = np.asarray(config.region_low, dtype=np.float64)
    high = np.asarray(config.region_high, dtype=np.float64)
    extent = high - low
    geo_scale = np.array([config.area_size[0], config.area_size[1], config.altitude_range[1]])
    q = x[:, 0:3]
    obs = np.empty((m, observation_dim(config)), dtype=np.float64)
    col = 0

    def put(block: np.ndarray) -> None:
        nonlocal col
        width = block.shape[1]
        obs[:, col:col + width] = block
        col += width

    put(boundary_distances(q, low, high) / np.repeat(extent, 2))
    put((q - low) / extent)
    if config.observe_flight_state:
        put(x[:, 3:6] / config.flight.max_speed_xy)
        put(((x[:, 6:9] + np.pi) % (2.0 * np.pi) - np.pi) / np.pi)
        put(x[:, 9:12] / np.pi)
    else:  # what a hovering UAV shows, as after an IM slot: at rest, level, its yaw kept
        put(np.zeros((m, 3)))
        put(np.column_stack([np.zeros((m, 2)), ((x[:, 8] + np.pi) % (2.0 * np.pi) - np.pi) / np.pi]))
        put(np.zeros((m, 3)))
    put(k * per_agent(last_rho))
    rel = (ue_pos[None, :, :] - q[:, None, :]) / geo_scale
    put(np.take_along_axis(rel, order[:, :, None], axis=1).reshape(m, 3 * k))
    put((10.0 * np.log10(per_agent(beta)) + GAIN_OFFSET_DB) / GAIN_SCALE_DB)
    put(per_agent(np.log10(1.0 + total_interference / noise_power) / INTERFERENCE_SCALE))
    put(per_agent(se / SE_SCALE))
    if m > 1:
        others = ~np.eye(m, dtype=bool)
        rel = (q[None, :, :] - q[:, None, :]) / geo_scale  # rel[m, i] = q_i - q_m
        put(rel[others].reshape(m, 3 * (m - 1)))
        put(service_overlap(beta)[others].reshape(m, m - 1))
    return obs.astype(np.float32)
