"""A decentralized action prior and assignment features, computed from one agent's own observation.

From o_m alone (the layout of :mod:`lere.env.observation`) agent m knows every UE's offset
u_k - q_m (``ue_rel``), every other UAV's offset q_i - q_m (``nbr_rel``), its own altitude
(``position``) and its large-scale gains beta_mk (``ue_gain``). That is enough for:

- the **Voronoi assignment**: UE k is *mine* when no other UAV is nearer to it (3-D distance,
  u_k - q_i = (u_k - q_m) - (q_i - q_m)). With one actor shared by all UAVs nothing else in the
  observation says which users are whose, and every UAV heads for the strongest cluster;
- the **Lloyd step** of :class:`lere.baselines.LloydPPA`: toward the horizontal centroid of my UEs and
  the prior altitude; a UAV whose cell is empty heads for its nearest UE;
- **PPA power**: rho_mk = beta_mk / sum_k' beta_mk' (Özdogan et al. 2019), written as a power action
  through the env's mapping exactly as :func:`lere.env.actions.power_to_action` does.

The shared learner (:mod:`lere.marl.shared`) feeds the features to its networks and writes its
action as a residual on the prior (docs/design.md "Learner"). Everything is torch, batched over any
leading axes, and uses nothing but the observation: the policy stays decentralized.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from lere.config import ScenarioConfig
from lere.env.observation import GAIN_OFFSET_DB, GAIN_SCALE_DB, observation_layout

__all__ = ["ObservationPrior"]


class ObservationPrior:
    """Assignment features and the Lloyd-PPA prior action of observations ``(..., O)``.

    ``altitude_fraction`` places the Lloyd step's altitude in Q's altitude range (0 = z_min).
    """

    def __init__(self, scenario: ScenarioConfig, altitude_fraction: float) -> None:
        if not 0.0 <= altitude_fraction <= 1.0:
            raise ValueError(f"altitude_fraction must lie in [0, 1], got {altitude_fraction!r}")
        self.n_uavs, self.n_ues = scenario.n_uavs, scenario.n_ues
        self.blocks = dict(observation_layout(scenario))
        z_lo, z_hi = scenario.altitude_range
        self.z_low, self.z_extent = z_lo, z_hi - z_lo
        self.z_target = z_lo + altitude_fraction * (z_hi - z_lo)
        self.geo_scale = torch.tensor([scenario.area_size[0], scenario.area_size[1], z_hi], dtype=torch.float32)
        self.dq_max = torch.tensor(scenario.max_displacement, dtype=torch.float32)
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

    def _cells(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """UE offsets (..., K, 3), the 'mine' indicators (..., K) and own distances (..., K)."""
        ue, nbr = self._offsets(obs)
        own = torch.linalg.vector_norm(ue, dim=-1)                                          # (..., K)
        if self.n_uavs == 1:
            return ue, torch.ones_like(own), own
        other = torch.linalg.vector_norm(ue.unsqueeze(-3) - nbr.unsqueeze(-2), dim=-1)      # (..., M-1, K)
        return ue, (own <= other.min(dim=-2).values).to(obs.dtype), own

    def features(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`assignment` and :meth:`action` from one pass over the geometry."""
        ue, mine, own = self._cells(obs)
        count = mine.sum(dim=-1, keepdim=True)
        centroid = (ue[..., :2] * mine.unsqueeze(-1)).sum(dim=-2) / count.clamp_min(1.0)    # (..., 2)
        nearest = torch.gather(ue[..., :2], -2, own.argmin(dim=-1)[..., None, None].expand(*own.shape[:-1], 1, 2))
        centroid = torch.where(count > 0, centroid, nearest.squeeze(-2))
        z = self.z_low + obs[..., self.blocks["position"]][..., 2:3] * self.z_extent
        move = torch.cat([centroid, self.z_target - z], dim=-1)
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
