"""A slot's :class:`lere.record.StepRecord`, filled from the realized flight and the radio at its positions."""

from __future__ import annotations

from typing import Any

import numpy as np

from lere.config import ScenarioConfig
from lere.env.observation import boundary_distances
from lere.flight import QuadState
from lere.record import StepRecord

__all__ = ["slot_record"]

_TINY = 1e-9


def slot_record(config: ScenarioConfig, t: int, state: QuadState, q_start: np.ndarray, v_start: np.ndarray,
                q_tgt: np.ndarray, rho: np.ndarray, ue_positions: np.ndarray, stats: Any, terms: Any) -> StepRecord:
    """Slot ``t``'s record: the UAVs flew from ``q_start`` (M,3) with ``v_start`` (M,3) towards ``q_tgt`` (M,3)
    and ended in ``state``; ``stats`` / ``terms`` are the channel statistics and downlink terms at its positions
    under the power allocation ``rho`` (M,K)."""
    low = np.asarray(config.region_low, dtype=np.float64)
    high = np.asarray(config.region_high, dtype=np.float64)
    q_act = state.position
    v = state.velocity
    error = np.linalg.norm(q_act - q_tgt, axis=1)
    move = q_tgt - q_start
    displacement = np.linalg.norm(move, axis=1)
    start_speed = np.linalg.norm(v_start, axis=1)
    # cos of the angle between the initial velocity and the commanded direction; 1 when either is ~0.
    both = (start_speed > _TINY) & (displacement > _TINY)
    dot = np.einsum("ij,ij->i", v_start, move)
    cos_theta = np.where(both, dot / np.where(both, start_speed * displacement, 1.0), 1.0)
    diff = q_act[:, None, :] - q_act[None, :, :]
    pair = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    np.fill_diagonal(pair, np.inf)
    return StepRecord(
        t=t, n_slots=config.episode_length, q_start=q_start, v_start=v_start, q_tgt=q_tgt, q_act=q_act,
        v=v, attitude=state.attitude, omega=state.omega, position_error=error,
        displacement=displacement, per=error / np.maximum(displacement, config.per_min_displacement),
        speed=np.linalg.norm(v, axis=1), start_speed=start_speed, cos_theta_v=np.clip(cos_theta, -1.0, 1.0),
        ue_pos=ue_positions, distance=stats.distance, beta=stats.beta, kappa=stats.kappa,
        p_los=stats.p_los, se=terms.se, sinr=terms.sinr, signal=terms.signal, interference=terms.interference,
        total_interference=terms.total_interference, noise_power=config.radio.noise_power, rho=rho,
        p_dl=rho * config.radio.max_power, tx_power=terms.tx_power,
        boundary_distance=boundary_distances(q_act, low, high), pair_distance=pair,
        region_low=low, region_high=high, d_min=config.min_separation,
        max_speed=config.flight.max_speed_xy, se_mean=float(np.mean(terms.se)))
