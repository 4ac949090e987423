"""A decentralized action prior and assignment features, computed from one agent's own observation.

From o_m alone (the layout of :mod:`lere.env.observation`) agent m knows every UE's offset
u_k - q_m (``ue_rel``), every other UAV's offset q_i - q_m (``nbr_rel``), its own altitude
(``position``) and its large-scale gains beta_mk (``ue_gain``). That is enough for:

- the **Voronoi assignment**: UE k is *mine* when no other UAV is nearer to it (3-D distance,
  u_k - q_i = (u_k - q_m) - (q_i - q_m)). With one actor shared by all UAVs nothing else in the
  observation says which users are whose, and every UAV heads for the strongest cluster;
- the **Lloyd step** of :class:`lere.baselines.LloydPPA` (``kind="lloyd-ppa"``): toward the horizontal
  centroid of my UEs and the prior altitude; a UAV whose cell is empty heads for its nearest UE;
- the **K-means step** (``kind="kmeans-ppa"``): every agent clusters the same UE layout the same way
  (K-means on the horizontal UE positions, M clusters, a deterministic farthest-first start from every
  UE, the lowest inertia kept), matches the clusters to the UAVs by the least total horizontal distance
  over all M! matchings, and heads for its own centre at the prior altitude; "mine" are its cluster's
  UEs. The result depends on the layout and the UAV positions, not on the frame or the UE order of
  the observation, so all agents agree on it without talking. Lloyd's rule from the UAVs' positions
  stops in the nearest local optimum; the restarts reach K-means-PPA's clustering (docs/design.md
  "Learner");
- the **altitude search** of the K-means step (``altitudes > 1``): the common altitude among
  ``altitudes`` candidates spread over Q's range with the highest average SE at the K-means centres
  under PPA power (:func:`lere.baselines.kmeans_ppa.ppa_mean_se`, :data:`ALTITUDE_REALIZATIONS` draws
  from a fixed seed), as K-means-PPA searches it. Every agent evaluates the same canonical geometry (UEs
  and centres relative to the UE centroid, sorted by x), so they agree; the result is a function of
  the layout alone and is memoised per layout, so it costs one search per episode, not per step;
- **PPA power**: rho_mk = beta_mk / sum_k' beta_mk' (Özdogan et al. 2019), written as a power action
  through the env's mapping exactly as :func:`lere.env.actions.power_to_action` does.

The shared learner (:mod:`lere.marl.shared_learner`) feeds the features to its networks and writes its
action as a residual on the prior (docs/design.md "Learner"). Everything is torch, batched over any
leading axes, and uses nothing but the observation: the policy stays decentralized.
"""

from __future__ import annotations

import itertools
import math
from collections import OrderedDict

import numba
import numpy as np
import torch

from lere.baselines.kmeans_ppa import ppa_mean_se
from lere.config import ScenarioConfig, is_integer
from lere.env.observation import GAIN_OFFSET_DB, GAIN_SCALE_DB, observation_layout

__all__ = ["ObservationPrior", "PRIOR_KINDS", "kmeans_centres"]

PRIOR_KINDS = ("lloyd-ppa", "kmeans-ppa")
"""the deployment rules :class:`ObservationPrior` computes"""

KMEANS_ITERATIONS = 10
"""the most Lloyd iterations per K-means start (a start stops early once no label changes; K ~ 10 UEs
settle in 2-5)"""
MAX_MATCHED_UAVS = 7
"""the K-means prior enumerates all M! cluster-to-UAV matchings (5040 at M = 7)"""
ALTITUDE_REALIZATIONS = 8
"""channel draws per candidate of the altitude search: on 30 selection layouts the altitude R = 8 picks
scores 5.30 bit/s/Hz at R = 200 against 5.31 for the R = 200 choice (docs/design.md "Learner")"""
ALTITUDE_CACHE_SIZE = 4096
"""layouts whose searched altitude is memoised (a replay buffer of 10^5 slots holds 10^3 episodes)"""


class ObservationPrior:
    """Assignment features and the prior action of observations ``(..., O)``.

    ``altitude_fraction`` places the step's altitude in Q's altitude range (0 = z_min); ``kind`` is one
    of :data:`PRIOR_KINDS` (see the module docstring); ``altitudes`` > 1 replaces the fixed altitude of
    the K-means step by a search over that many common altitudes (the Lloyd step keeps the fixed one).
    """

    def __init__(self, scenario: ScenarioConfig, altitude_fraction: float, kind: str = "lloyd-ppa",
                 altitudes: int = 1) -> None:
        if not 0.0 <= altitude_fraction <= 1.0:
            raise ValueError(f"altitude_fraction must lie in [0, 1], got {altitude_fraction!r}")
        if not is_integer(altitudes, 1, 64):
            raise ValueError(f"altitudes must be an integer in [1, 64], got {altitudes!r}")
        if kind not in PRIOR_KINDS:
            raise ValueError(f"kind must be one of {PRIOR_KINDS}, got {kind!r}")
        if kind == "kmeans-ppa" and not 1 <= scenario.n_uavs <= min(scenario.n_ues, MAX_MATCHED_UAVS):
            raise ValueError(f"the 'kmeans-ppa' prior needs 1 <= n_uavs <= min(n_ues, {MAX_MATCHED_UAVS}), got "
                             f"n_uavs = {scenario.n_uavs}, n_ues = {scenario.n_ues}")
        self.kind = kind
        self.n_uavs, self.n_ues = scenario.n_uavs, scenario.n_ues
        # every matching of the M clusters to the UAVs [me, others in ascending index]
        self._matchings = torch.tensor(list(itertools.permutations(range(self.n_uavs))), dtype=torch.long)
        self.blocks = dict(observation_layout(scenario))
        z_lo, z_hi = scenario.altitude_range
        self.z_low, self.z_extent = z_lo, z_hi - z_lo
        self.z_target = z_lo + altitude_fraction * (z_hi - z_lo)
        self.scenario = scenario
        self.altitude_candidates = np.linspace(z_lo, z_hi, altitudes) if kind == "kmeans-ppa" and altitudes > 1 else None
        self._altitude_memo: OrderedDict[bytes, float] = OrderedDict()
        self.geo_scale = torch.tensor([scenario.area_size[0], scenario.area_size[1], z_hi], dtype=torch.float32)
        self.dq_max = torch.tensor(scenario.max_displacement, dtype=torch.float32)
        self.absolute = scenario.position_action == "absolute"
        self.extent = torch.tensor(np.subtract(scenario.region_high, scenario.region_low), dtype=torch.float32)
        self.power_gain = float(scenario.power_action_gain)
        self.action_dim = 3 + self.n_ues

    @property
    def feature_dim(self) -> int:
        """Width of :meth:`assignment`: K 'mine' indicators and the cell share."""
        return self.n_ues + 1

    def _offsets(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """UE offsets u_k - q_m (..., K, 3) and other-UAV offsets q_i - q_m (..., M-1, 3) [m]."""
        k = self.n_ues
        ue = obs[..., self.blocks["ue_rel"]].reshape(*obs.shape[:-1], k, 3) * self.geo_scale
        nbr = obs[..., self.blocks["nbr_rel"]].reshape(*obs.shape[:-1], self.n_uavs - 1, 3) * self.geo_scale
        return ue, nbr

    def assignment(self, obs: torch.Tensor) -> torch.Tensor:
        """``(..., K+1)``: 1 for each UE (in the observation's UE order) no other UAV is nearer to, then
        the fraction of all UEs that are mine."""
        return self.features(obs)[0]

    def action(self, obs: torch.Tensor) -> torch.Tensor:
        """The prior action ``(..., 3+K)`` in [-1, 1]: the Lloyd step, then PPA power in the UE order."""
        return self.features(obs)[1]

    def _voronoi_cells(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """UE offsets (..., K, 3), the 'mine' indicators (..., K) and own distances (..., K)."""
        ue, nbr = self._offsets(obs)
        own = torch.linalg.vector_norm(ue, dim=-1)                                          # (..., K)
        if self.n_uavs == 1:
            return ue, torch.ones_like(own), own
        other = torch.linalg.vector_norm(ue.unsqueeze(-3) - nbr.unsqueeze(-2), dim=-1)      # (..., M-1, K)
        return ue, (own <= other.min(dim=-2).values).to(obs.dtype), own

    def _lloyd_target(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """'Mine' (..., K) and the horizontal offset to my Voronoi cell's centroid (..., 2)."""
        ue, mine, own = self._voronoi_cells(obs)
        count = mine.sum(dim=-1, keepdim=True)
        centroid = (ue[..., :2] * mine.unsqueeze(-1)).sum(dim=-2) / count.clamp_min(1.0)    # (..., 2)
        nearest = torch.gather(ue[..., :2], -2, own.argmin(dim=-1)[..., None, None].expand(*own.shape[:-1], 1, 2))
        return mine, torch.where(count > 0, centroid, nearest.squeeze(-2))

    def _kmeans_target(self, obs: torch.Tensor, joint: bool) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """'Mine' (..., K), the horizontal offset to my matched K-means centre (..., 2) and the altitude
        [m] to fly at (..., 1)."""
        ue, nbr = self._offsets(obs)
        points = ue[..., :2]                                                                 # (..., K, 2)
        if joint:
            # obs (..., M, O) of one time step: the agents see one layout, so cluster it once, in agent
            # 0's frame, and shift the centres into agent m's frame by q_m - q_0 (agent 0's nbr_rel).
            centres = self._cluster(points[..., 0, :, :])                                    # (..., C, 2)
            altitude = self._altitude(ue[..., 0, :, :], centres).unsqueeze(-2).expand(*points.shape[:-2], 1)
            shift = torch.cat([torch.zeros_like(nbr[..., 0, :1, :2]), nbr[..., 0, :, :2]], dim=-2)
            centres = centres.unsqueeze(-3) - shift.unsqueeze(-2)                            # (..., M, C, 2)
        else:
            centres = self._cluster(points)                                                  # (..., C, 2)
            altitude = self._altitude(ue, centres)
        uavs = torch.cat([torch.zeros_like(points[..., :1, :]), nbr[..., :2]], dim=-2)      # (..., M, 2), me first
        dist = torch.linalg.vector_norm(uavs.unsqueeze(-2) - centres.unsqueeze(-3), dim=-1)  # (..., UAV, centre)
        # cost of every matching: sum over UAVs i of dist[i, matching[i]]
        rows = torch.arange(self.n_uavs)
        cost = dist[..., rows, self._matchings].sum(dim=-1)                                 # (..., M!)
        mine_centre = self._matchings[:, 0][cost.argmin(dim=-1)]                            # (...,)
        target = torch.gather(centres, -2, mine_centre[..., None, None].expand(*mine_centre.shape, 1, 2)).squeeze(-2)
        label = torch.linalg.vector_norm(points.unsqueeze(-2) - centres.unsqueeze(-3), dim=-1).argmin(dim=-1)
        return (label == mine_centre.unsqueeze(-1)).to(obs.dtype), target, altitude

    def _altitude(self, ue: torch.Tensor, centres: torch.Tensor) -> torch.Tensor:
        """The altitude [m] (..., 1) of the K-means step for UE offsets (..., K, 3) and centres (..., C, 2)
        in one frame: the fixed prior altitude, or the searched one (see the module docstring)."""
        lead = ue.shape[:-2]
        if self.altitude_candidates is None:
            return torch.full((*lead, 1), self.z_target, dtype=ue.dtype)
        ue_xy = ue[..., :2].detach().reshape(-1, self.n_ues, 2).to("cpu", torch.float64).numpy()
        origin = ue_xy.mean(axis=1, keepdims=True)
        ue_c = ue_xy - origin
        ue_c = np.take_along_axis(ue_c, np.argsort(ue_c[..., 0], axis=1)[..., None], axis=1)
        # Observations are float32: rounding to 0.1 m makes every agent's view of a layout one key.
        keys = np.round(ue_c, 1)
        out = np.empty(ue_xy.shape[0])
        for i in range(ue_xy.shape[0]):
            key = keys[i].tobytes()
            if key not in self._altitude_memo:
                # the centres are needed only to search a layout not seen before
                cen = centres.detach().reshape(-1, self.n_uavs, 2)[i].to("cpu", torch.float64).numpy() - origin[i]
                self._altitude_memo[key] = self._search_altitude(ue_c[i], cen[np.argsort(cen[:, 0])])
                if len(self._altitude_memo) > ALTITUDE_CACHE_SIZE:
                    self._altitude_memo.popitem(last=False)
            self._altitude_memo.move_to_end(key)
            out[i] = self._altitude_memo[key]
        return torch.from_numpy(out).to(ue.dtype).reshape(*lead, 1)

    def _search_altitude(self, ue_xy: np.ndarray, centres: np.ndarray) -> float:
        """The candidate altitude [m] with the highest PPA SE at the centres (C,2) for the UEs (K,2)."""
        z = self.altitude_candidates
        ue = np.column_stack([ue_xy, np.full(self.n_ues, self.scenario.radio.ue_height)])
        sets = np.concatenate([np.broadcast_to(centres, (z.size, *centres.shape)),
                               np.broadcast_to(z[:, None, None], (z.size, centres.shape[0], 1))], axis=-1)
        return float(z[int(np.argmax(ppa_mean_se(sets, ue, self.scenario, ALTITUDE_REALIZATIONS, seed=0)))])

    def _cluster(self, points: torch.Tensor) -> torch.Tensor:
        """K-means centres (..., M, 2) of UE offsets (..., K, 2), by the compiled kernel (no gradient)."""
        flat = points.detach().reshape(-1, self.n_ues, 2).to("cpu", torch.float64).numpy()
        centres = torch.from_numpy(kmeans_centres(flat, self.n_uavs)).to(points)
        return centres.reshape(*points.shape[:-2], self.n_uavs, 2)

    def features(self, obs: torch.Tensor, joint: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`assignment` and :meth:`action` from one pass over the geometry.

        ``joint``: ``obs`` is ``(..., M, O)``, the M agents' observations of one time step (a replay
        minibatch). The result is the same; the K-means prior then clusters each layout once instead of
        once per agent (training is centralized; acting stays per agent).
        """
        if self.kind == "lloyd-ppa":
            mine, centroid = self._lloyd_target(obs)
            altitude = torch.full_like(centroid[..., :1], self.z_target)
        else:
            mine, centroid, altitude = self._kmeans_target(obs, joint)
        position = obs[..., self.blocks["position"]]                    # (q_m - Q_low) / extent of Q
        z = self.z_low + position[..., 2:3] * self.z_extent
        move = torch.cat([centroid, altitude.to(z) - z], dim=-1)
        if self.absolute:  # the goal itself, as lere.env.actions.position_to_action writes it
            step = torch.clamp(2.0 * (position + move / self.extent) - 1.0, -1.0, 1.0)
        else:
            step = torch.clamp(move / self.dq_max, -1.0, 1.0)
        assignment = torch.cat([mine, mine.mean(dim=-1, keepdim=True)], dim=-1)
        return assignment, torch.cat([step, self._ppa_action(obs)], dim=-1)

    def _ppa_action(self, obs: torch.Tensor) -> torch.Tensor:
        """PPA ratios from the gain feature, inverted through the power mapping as ``power_to_action``."""
        beta_db = obs[..., self.blocks["ue_gain"]] * GAIN_SCALE_DB - GAIN_OFFSET_DB
        rho = torch.softmax(beta_db * (math.log(10.0) / 10.0), dim=-1)      # beta / sum(beta), overflow-free
        c = self.power_gain
        s_hi, s_lo = 1.0 / (1.0 + np.exp(-c)), 1.0 / (1.0 + np.exp(c))
        # A full-budget row may be scaled by any lambda >= 1; the largest keeping s <= sigmoid(c).
        lam = torch.clamp(s_hi / rho.max(dim=-1, keepdim=True).values, min=1.0)
        s = torch.clamp(rho * lam, s_lo, s_hi)
        return torch.clamp(torch.log(s / (1.0 - s)) / c, -1.0, 1.0)


@numba.njit(cache=True)
def kmeans_centres(points: np.ndarray, n_clusters: int) -> np.ndarray:
    """K-means centres (N, C, 2) of each point set in ``points`` (N, K, 2): one farthest-first start
    from every point, :data:`KMEANS_ITERATIONS` Lloyd iterations each, the start with the lowest
    inertia kept.

    The set of starts and their outcome do not depend on the order or the frame of the points (up to
    rounding), which is what lets every agent find the same clustering from its own observation.
    Compiled: a replay minibatch holds ~10^3 observations, each with K starts.
    """
    n, k = points.shape[0], points.shape[1]
    out = np.empty((n, n_clusters, 2))
    centres = np.empty((n_clusters, 2))
    sums = np.empty((n_clusters, 3))
    nearest = np.empty(k)
    label = np.empty(k, dtype=np.int64)
    for i in range(n):
        pts = points[i]
        best_inertia = np.inf
        for start in range(k):
            centres[0] = pts[start]
            for j in range(k):
                nearest[j] = (pts[j, 0] - centres[0, 0]) ** 2 + (pts[j, 1] - centres[0, 1]) ** 2
            for c in range(1, n_clusters):
                far = np.argmax(nearest)
                centres[c] = pts[far]
                for j in range(k):
                    d = (pts[j, 0] - centres[c, 0]) ** 2 + (pts[j, 1] - centres[c, 1]) ** 2
                    nearest[j] = min(nearest[j], d)
            for j in range(k):
                label[j] = -1
            for _ in range(KMEANS_ITERATIONS):
                moved = False
                for j in range(k):
                    best, best_d = 0, np.inf
                    for c in range(n_clusters):
                        d = (pts[j, 0] - centres[c, 0]) ** 2 + (pts[j, 1] - centres[c, 1]) ** 2
                        if d < best_d:
                            best, best_d = c, d
                    moved |= label[j] != best
                    label[j] = best
                if not moved:                     # converged: the centres are the means of the labels
                    break
                _cluster_means(pts, label, centres, sums)
            inertia = _hartigan_refine(pts, label, centres, sums)
            if inertia < best_inertia:
                best_inertia = inertia
                out[i] = centres
    return out


@numba.njit(cache=True)
def _cluster_means(pts: np.ndarray, label: np.ndarray, centres: np.ndarray, sums: np.ndarray) -> None:
    """Centres (C, 2) <- the means of the points each label holds; an empty cluster keeps its centre.
    ``sums`` (C, 3) ends holding the per-cluster coordinate sums and counts."""
    sums[:] = 0.0
    for j in range(pts.shape[0]):
        sums[label[j], 0] += pts[j, 0]
        sums[label[j], 1] += pts[j, 1]
        sums[label[j], 2] += 1.0
    for c in range(centres.shape[0]):
        if sums[c, 2] > 0.0:
            centres[c, 0] = sums[c, 0] / sums[c, 2]
            centres[c, 1] = sums[c, 1] / sums[c, 2]


@numba.njit(cache=True)
def _hartigan_refine(pts: np.ndarray, label: np.ndarray, centres: np.ndarray, sums: np.ndarray) -> float:
    """Hartigan-Wong single-point moves from a Lloyd fixed point: move a point to another cluster
    whenever that lowers the inertia counting the shift of both means (n_b/(n_b+1) |x-c_b|^2 <
    n_a/(n_a-1) |x-c_a|^2), until no move helps. Lloyd's fixed points are not all such optima; this
    escapes many of its poor local minima at the cost of a few passes. Returns the final inertia.
    ``sums`` (C, 3) is scratch; ``label`` and ``centres`` are updated in place."""
    k, n_clusters = pts.shape[0], centres.shape[0]
    _cluster_means(pts, label, centres, sums)
    for _ in range(4 * k):
        moved = False
        for j in range(k):
            a = label[j]
            n_a = sums[a, 2]
            if n_a <= 1.0:
                continue
            loss_out = n_a / (n_a - 1.0) * ((pts[j, 0] - centres[a, 0]) ** 2 + (pts[j, 1] - centres[a, 1]) ** 2)
            best, best_gain = -1, loss_out
            for b in range(n_clusters):
                if b == a:
                    continue
                n_b = sums[b, 2]
                gain_in = n_b / (n_b + 1.0) * ((pts[j, 0] - centres[b, 0]) ** 2 + (pts[j, 1] - centres[b, 1]) ** 2)
                if gain_in < best_gain - 1e-9:
                    best, best_gain = b, gain_in
            if best >= 0:
                for c, sign in ((a, -1.0), (best, 1.0)):
                    sums[c, 0] += sign * pts[j, 0]
                    sums[c, 1] += sign * pts[j, 1]
                    sums[c, 2] += sign
                    centres[c, 0] = sums[c, 0] / sums[c, 2]
                    centres[c, 1] = sums[c, 1] / sums[c, 2]
                label[j] = best
                moved = True
        if not moved:
            break
    inertia = 0.0
    for j in range(k):
        inertia += (pts[j, 0] - centres[label[j], 0]) ** 2 + (pts[j, 1] - centres[label[j], 1]) ** 2
    return inertia
