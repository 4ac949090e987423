"""A2G geometry and large-scale propagation (Section II-A).

Distances, elevation and azimuth from the realized UAV positions to the UEs, the LoS probability,
the Rician factor and the large-scale fading gain. All functions are vectorised over (M, K).
"""

from __future__ import annotations

import numpy as np

from lere.config import RadioParams

__all__ = ["geometry", "los_probability", "rician_factor", "large_scale_fading"]


def geometry(uav_pos: np.ndarray, ue_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance d_mk [m], elevation alpha_mk [rad] and azimuth phi_mk [rad], each (M, K).

    The azimuth is the angle of UE k seen from UAV m in the horizontal plane, measured from the world
    x axis (``atan2(dy, dx)``); ``atan2`` makes a UE exactly below a UAV well defined (phi = 0,
    alpha = pi/2) instead of NaN.
    """
    diff = ue_pos[None, :, :] - uav_pos[:, None, :]
    horizontal = np.hypot(diff[..., 0], diff[..., 1])
    height = -diff[..., 2]  # UAV above UE: positive
    distance = np.hypot(horizontal, height)
    elevation = np.arctan2(height, horizontal)
    azimuth = np.arctan2(diff[..., 1], diff[..., 0])
    return distance, elevation, azimuth


def _log_odds(elevation: np.ndarray, params: RadioParams) -> np.ndarray:
    """ln(P/(1-P)) = zeta (alpha_deg - vartheta) - ln(vartheta) for the sigmoid LoS model."""
    return params.los_b * (np.degrees(elevation) - params.los_a) - np.log(params.los_a)


def los_probability(elevation: np.ndarray, params: RadioParams) -> np.ndarray:
    """P_LoS = 1 / (1 + vartheta exp(-zeta (180/pi alpha - vartheta)))."""
    return 1.0 / (1.0 + np.exp(-_log_odds(elevation, params)))


def rician_factor(distance: np.ndarray, elevation: np.ndarray, params: RadioParams) -> np.ndarray:
    """kappa = min(10^(1.3 - 0.003 d), P/(1-P)).

    P/(1-P) is evaluated as exp(log-odds), which stays finite as P -> 1 (no 1 - P cancellation).
    """
    odds = np.exp(np.minimum(_log_odds(elevation, params), 700.0))
    return np.minimum(10.0 ** (1.3 - 0.003 * distance), odds)


def large_scale_fading(distance: np.ndarray, p_los: np.ndarray, params: RadioParams) -> np.ndarray:
    """beta_mk (linear), Eq. (beta): free-space loss plus the LoS/NLoS-weighted excess loss."""
    fspl_db = 20.0 * np.log10(4.0 * np.pi * params.carrier_frequency * distance / params.speed_of_light)
    beta_db = -fspl_db - p_los * params.excess_loss_los_db - (1.0 - p_los) * params.excess_loss_nlos_db
    return 10.0 ** (beta_db / 10.0)
