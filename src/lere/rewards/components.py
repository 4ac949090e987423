"""Reward components of the paper (Section VIII-B, Table "Hybrid Reward Evolution"), as pure functions.

Every function reads one step record (a :class:`~lere.record.StepRecord`, a
:class:`~lere.rewards.reward_context.RewardContext`, or anything with the same attributes) and returns a
float (global terms) or an (M,) array (local terms). Signs: every component is a magnitude —
incentives and penalties are both >= 0 — and the reward's weight carries the sign
(``"P_bou": -0.5``).

Choices the paper leaves open (all documented constants below, overridable by keyword):

* powers and interference are normalised by the noise power sigma^2 before any ``log10(1 + .)``:
  raw watts (I_k ~ 1e-12 W) would make ``log10(1 + I_k)`` identically ~0;
* ``P^C-F`` uses the end-of-slot speed ||v|| (the residual motion the action leaves, which drives the
  next slot's error) and ``cos theta_v`` between the start velocity and the commanded direction (how
  well the command agrees with the momentum it inherits), with eta_v = 1, eta_theta = 0.5 and
  v_max = the record's ``max_speed`` (the horizontal speed cap, 12 m/s by default);
* ``B^exec-SE`` uses eta_F = 2 (a PER of 0.1 keeps ~80 % of the SE share, 0.5 keeps ~30 %);
* the hard boundary penalty is an indicator (1 when q_act is within ``BOUNDARY_MARGIN`` of a face of Q
  or outside it), the barrier is a quadratic ramp over the outer ``BARRIER_FRACTION`` of each axis;
* collisions use the pair distances of the realized positions against d_min;
* the epsilons of chi_mk and B^L-SE are pure guards (1e-12 sigma^2 and 1e-9 bit/s/Hz), not shaping.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "ETA_F", "ETA_V", "ETA_THETA", "EPS_CHI", "EPS_SHARE", "BOUNDARY_MARGIN", "BARRIER_FRACTION",
    "POSITION_ERROR_SCALE",
    "se_mean", "interference_penalty", "effective_interference_penalty", "effective_interference_mean",
    "beta_bar", "channel_gain_incentive", "chi", "local_se_share", "exec_se_share",
    "per_penalty", "coupled_flight_penalty", "boundary_penalty", "barrier_penalty",
    "collision_penalty", "collision_indicator", "position_error_penalty",
]

ETA_F: float = 2.0
"""eta_F: flight-error coupling of B^exec-SE = B^L-SE exp(-eta_F P^C-F)"""
ETA_V: float = 1.0
"""eta_v: speed coupling in P^C-F"""
ETA_THETA: float = 0.5
"""eta_theta: velocity-alignment coupling in P^C-F"""
EPS_CHI: float = 1e-12
"""epsilon of chi_mk, in units of sigma^2 (received powers below 1e-12 sigma^2 are nothing)"""
EPS_SHARE: float = 1e-9
"""epsilon of B^L-SE [bit/s/Hz]"""
BOUNDARY_MARGIN: float = 1.0
"""[m] the hard boundary penalty fires within this distance of a face of Q (or outside Q)"""
BARRIER_FRACTION: float = 0.05
"""width of the barrier band as a fraction of each axis extent of Q (50 m in x, y; 7.5 m in z)"""
_LN10 = math.log(10.0)

POSITION_ERROR_SCALE: float = 10.0
"""[m] the Human position-error penalty counts ||q_act - q_tgt|| in units of this length"""


def se_mean(rec: Any) -> float:
    """S^dl (bar): the average downlink SE over the K UEs [bit/s/Hz] (Eq. P1a objective)."""
    se = np.asarray(rec.se)
    return float(se.sum()) / se.shape[0]


def interference_penalty(rec: Any) -> float:
    """P^interf = (1/K) sum_k log10(1 + I_k / sigma^2), I_k the inter-user interference (sum over l != k).

    I_k is normalised by the noise power sigma^2 (interference-to-noise ratio), see the module docstring.
    """
    x = np.asarray(rec.interference)
    return float(np.log1p(x / rec.noise_power).sum()) / (x.shape[0] * _LN10)


def effective_interference_mean(rec: Any) -> float:
    """I^dl (bar) = (1/K) sum_k I_k^dl: all non-noise terms of the SINR denominator, raw [W]."""
    return float(np.mean(rec.total_interference))


def effective_interference_penalty(rec: Any) -> float:
    """EUREKA's I^dl penalty on a usable scale: (1/K) sum_k log10(1 + I_k^dl / sigma^2)."""
    x = np.asarray(rec.total_interference)
    return float(np.log1p(x / rec.noise_power).sum()) / (x.shape[0] * _LN10)


def beta_bar(rec: Any) -> float:
    """beta (bar) = (1/K) sum_k (1/M) sum_m beta_mk: mean large-scale gain, linear (~1e-9, raw)."""
    return float(np.mean(rec.beta))


def channel_gain_incentive(rec: Any) -> float:
    """EUREKA's beta (bar) incentive on a usable scale: log10(1 + beta_bar / sigma^2) (about 3 to 4)."""
    return math.log10(1.0 + beta_bar(rec) / rec.noise_power)


def chi(rec: Any, eps: float = EPS_CHI) -> np.ndarray:
    """chi_mk = p_mk beta_mk / (sum_i p_ik beta_ik + eps): UAV m's share of UE k's received power, (M,K).

    The products are taken in units of sigma^2 so that eps is a relative guard, not a distortion.
    """
    g = np.asarray(rec.p_dl) * np.asarray(rec.beta)
    return g / (g.sum(axis=0) + eps * rec.noise_power)  # = (g/sigma^2) / (sum g/sigma^2 + eps)


def local_se_share(rec: Any, chi_mk: np.ndarray | None = None, eps: float = EPS_SHARE) -> np.ndarray:
    """B^L-SE_m = sum_k chi_mk S_k / (sum_k S_k + eps): UAV m's share of the sum SE, (M,), sums to <= 1."""
    c = chi(rec) if chi_mk is None else chi_mk
    se = np.asarray(rec.se)
    return c @ se / (se.sum() + eps)


def per_penalty(rec: Any) -> np.ndarray:
    """P^F_m = PER_m = ||q_act - q_tgt|| / ||q_tgt - q_0|| (floored denominator), (M,)."""
    return np.asarray(rec.per)


def coupled_flight_penalty(rec: Any, eta_v: float = ETA_V, eta_theta: float = ETA_THETA) -> np.ndarray:
    """P^C-F_m = P^F_m (1 + eta_v ||v_m|| / v_max + eta_theta (1 - cos theta_v,m)), (M,).

    ||v_m|| is the speed at the end of the slot, v_max the record's ``max_speed``, theta_v the angle
    between the start velocity and the commanded direction.
    """
    # 1 + eta_v s / v_max + eta_theta (1 - cos), with fewer temporaries
    shaping = (eta_v / rec.max_speed) * np.asarray(rec.speed) - eta_theta * np.asarray(rec.cos_theta_v)
    shaping += 1.0 + eta_theta
    return np.asarray(rec.per) * shaping


def exec_se_share(rec: Any, share: np.ndarray | None = None, p_cf: np.ndarray | None = None,
                  eta_f: float = ETA_F) -> np.ndarray:
    """B^exec-SE_m = B^L-SE_m exp(-eta_F P^C-F_m): the SE share discounted by the flight error, (M,)."""
    b = local_se_share(rec) if share is None else share
    p = coupled_flight_penalty(rec) if p_cf is None else p_cf
    return b * np.exp(-eta_f * p)


def boundary_penalty(rec: Any, margin: float = BOUNDARY_MARGIN) -> np.ndarray:
    """P^bou_m (hard): 1 when q_act,m is outside Q or within ``margin`` metres of one of its faces, else 0."""
    return (np.min(rec.boundary_distance, axis=1) < margin).astype(np.float64)


def barrier_penalty(rec: Any, fraction: float = BARRIER_FRACTION) -> np.ndarray:
    """P^bar_m = sum_faces max(0, 1 - d_face / w_axis)^2, w_axis = fraction * extent of Q on that axis, (M,).

    0 in the interior, 1 on a face, growing quadratically (and staying finite) outside Q, so an FM
    overshoot beyond the face is penalised smoothly instead of with a log barrier's infinity.
    """
    width = (np.asarray(rec.region_high) - np.asarray(rec.region_low)) * fraction
    bd = np.asarray(rec.boundary_distance)
    ramp = 1.0 - bd.reshape(bd.shape[0], 3, 2) / width[:, None]  # faces (lo, hi) per axis
    np.maximum(ramp, 0.0, out=ramp)
    ramp *= ramp
    return ramp.sum(axis=(1, 2))


def collision_penalty(rec: Any) -> np.ndarray:
    """P^c_m = sum_{i != m, d_mi < d_min} (2 - d_mi / d_min): 1 per neighbour at the limit, 2 at contact, (M,).

    Counts every neighbour violating Eq. (P1d) and grows with the depth of the violation.
    """
    d = np.asarray(rec.pair_distance) / rec.d_min
    return np.where(d < 1.0, 2.0 - d, 0.0).sum(axis=1)


def collision_indicator(rec: Any) -> np.ndarray:
    """P^col,H_m (Human): 1 when UAV m is closer than d_min to any other UAV, else 0, (M,)."""
    return (np.min(rec.pair_distance, axis=1) < rec.d_min).astype(np.float64)


def position_error_penalty(rec: Any, scale: float = POSITION_ERROR_SCALE) -> np.ndarray:
    """Human's position-error penalty ||q_act,m - q_tgt,m||_2 / scale (scale 10 m), (M,)."""
    return np.asarray(rec.position_error) / scale
