"""K-means-PPA: K-means deployment with channel-quality-proportional power allocation (Section VIII-C).

Deployment: K-means (scikit-learn, Kanungo et al. 2002) on the UEs' horizontal positions gives one
centre per UAV (``min(M, K)`` clusters; with fewer UEs than UAVs the surplus UAVs hold their start
position). Centres are assigned to UAVs by the minimum total 3-D distance from the UAVs' positions at
the start of the episode (``scipy.optimize.linear_sum_assignment``). Altitude rule: a small search
over ``n_altitudes`` common altitudes evenly spaced over Q's altitude range; the one with the
highest average downlink SE at the K-means centres under the PPA power below is kept (channel
statistics with the env's realization count, from a generator seeded by the episode). Centres are
not pushed apart to d_min: distinct K-means centres are far apart in practice, and a violation shows
up in the step record like any policy's.

Power (PPA, as Özdogan et al. 2019): each UAV spends its full budget in proportion to the
large-scale fading gain, ``rho_mk = beta_mk / sum_k' beta_mk'``, with beta at the UAV's current
realized position (``env.beta``). It is expressed through the env's power action exactly where the
action can reach it (``lere.env.actions.power_to_action``: ratios up to e^c between UEs); beyond that
the weakest UEs get the smallest reachable share.

Motion: every slot each UAV commands the move toward its target, capped per axis by dq_max; under
FM it flies there over the slots and keeps correcting from its realized position.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from lere.env.actions import map_power, position_to_action, power_to_action
from lere.env.uav_env import UavCellFreeEnv
from lere.config import ScenarioConfig, is_integer
from lere.radio import channel_statistics_batch, downlink_se

__all__ = ["KMeansPPA", "ppa_power", "kmeans_targets", "ppa_mean_se"]


def ppa_power(beta: np.ndarray) -> np.ndarray:
    """rho (M,K) with rho_mk = beta_mk / sum_k beta_mk (full budget per UAV, Özdogan et al. 2019)."""
    beta = np.asarray(beta, dtype=np.float64)
    if beta.ndim != 2 or not np.all(np.isfinite(beta)) or np.any(beta <= 0.0):
        raise ValueError(f"beta must be a finite positive (M, K) array, got shape {beta.shape}")
    return beta / beta.sum(axis=1, keepdims=True)


def ppa_mean_se(uav_sets: np.ndarray, ue_pos: np.ndarray, scenario: ScenarioConfig, realizations: int,
                seed: int, area: tuple[float, float] | None = None) -> np.ndarray:
    """Average downlink SE [bit/s/Hz] (A,) of each candidate deployment ``uav_sets`` (A,M,3) serving the
    UEs at ``ue_pos`` (K,3) with PPA power (through the env's power mapping); common random numbers:
    every candidate's channel statistics are drawn from a generator seeded ``seed``, so candidates
    differ only by their geometry. ``area`` as in :func:`lere.radio.channel_statistics`."""
    uav_sets = np.asarray(uav_sets, dtype=np.float64)
    ue = np.broadcast_to(np.asarray(ue_pos, dtype=np.float64), (uav_sets.shape[0], *np.shape(ue_pos)))
    rngs = [np.random.default_rng(seed) for _ in range(uav_sets.shape[0])]
    stats = channel_statistics_batch(uav_sets, ue, scenario.radio, realizations, rngs, area=area)
    return np.array([float(np.mean(downlink_se(st, map_power(power_to_action(ppa_power(st.beta), scenario),
                                                                 scenario)))) for st in stats])


def kmeans_targets(ue_xy: np.ndarray, uav_pos: np.ndarray, altitude: float, n_init: int,
                   random_state: int) -> np.ndarray:
    """Target positions (M,3): K-means centres of ``ue_xy`` (K,2) at ``altitude``, assigned to the UAVs
    at ``uav_pos`` (M,3) by minimum total distance; surplus UAVs (M > K) keep their position."""
    from sklearn.cluster import KMeans

    m, k = uav_pos.shape[0], ue_xy.shape[0]
    n_clusters = min(m, k)
    km = KMeans(n_clusters=n_clusters, n_init=n_init, random_state=random_state).fit(ue_xy)
    centres = np.column_stack([km.cluster_centers_, np.full(n_clusters, altitude)])
    cost = np.linalg.norm(uav_pos[:, None, :] - centres[None, :, :], axis=2)
    rows, cols = linear_sum_assignment(cost)
    targets = uav_pos.copy()
    targets[rows] = centres[cols]
    return targets


class KMeansPPA:
    """The K-means-PPA baseline as a :class:`lere.env.Policy` (see the module docstring)."""

    name = "kmeans-ppa"

    def __init__(self, seed: int = 0, n_init: int = 10, n_altitudes: int = 7) -> None:
        for label, value, lo in (("seed", seed, 0), ("n_init", n_init, 1), ("n_altitudes", n_altitudes, 1)):
            if not is_integer(value, lo):
                raise ValueError(f"{label} must be an integer >= {lo}, got {value!r}")
        self.seed = int(seed)
        self.n_init = int(n_init)
        self.n_altitudes = int(n_altitudes)
        self.targets: np.ndarray | None = None
        """(M,3) the episode's target positions (after reset)"""
        self.altitude: float | None = None
        """the chosen common altitude [m]"""
        self.altitude_scores: dict[float, float] = {}
        """candidate altitude [m] -> average SE [bit/s/Hz] found by the search"""

    def reset(self, env: UavCellFreeEnv) -> None:
        cfg = env.config
        if env.episode_seed is None:
            raise RuntimeError("KMeansPPA.reset: reset the env first")
        seq = np.random.SeedSequence([self.seed, env.episode_seed])
        random_state = int(seq.generate_state(1)[0])
        ue = env.ue_positions
        start = env.uav_positions
        z_lo, z_hi = cfg.altitude_range
        if self.n_altitudes > 1:
            candidates = np.linspace(z_lo, z_hi, self.n_altitudes)
        else:
            candidates = np.array([0.5 * (z_lo + z_hi)])
        sets = np.stack([kmeans_targets(ue[:, :2], start, float(z), self.n_init, random_state) for z in candidates])
        scores = ppa_mean_se(sets, ue, cfg, env.realizations, random_state, area=tuple(cfg.area_size))
        self.altitude_scores = {float(z): float(v) for z, v in zip(candidates, scores)}
        best = int(np.argmax(scores))     # the first of equal scores, as a strict '>' scan
        self.altitude, self.targets = float(candidates[best]), sets[best]

    def act(self, obs: np.ndarray, env: UavCellFreeEnv) -> np.ndarray:
        if self.targets is None:
            raise RuntimeError("KMeansPPA.act: call reset(env) first")
        cfg = env.config
        a_q = position_to_action(self.targets, env.uav_positions, cfg)
        a_rho = power_to_action(ppa_power(env.beta), cfg, env.ue_order)
        return np.concatenate([a_q, a_rho], axis=1)
