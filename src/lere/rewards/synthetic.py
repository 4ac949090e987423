"""Synthetic but physically consistent step records, for screening reward code without an environment.

The geometry is drawn in the default region Q; targets are clipped moves of at most dq_max; the realized
position misses the target by a PER in [0, 0.6) (a few slots hover exactly, IM-like), sometimes
overshooting a face of Q by up to 3 m; one slot in four puts two UAVs closer than d_min. The channel is a
simplified version of the paper's model (LoS probability, excess losses, Rician factor), and the SINR
terms follow the structure of Eq. (dl_sinr): a coherent desired signal, a non-coherent inter-user
interference I_k and a beamforming-uncertainty term so that I_k^dl >= I_k. Every derived field (PER,
speeds, cos theta_v, distances, boundary and pair distances, SE, powers) is computed from the drawn
quantities exactly as the environment defines it, so identities between fields hold.
"""

from __future__ import annotations

import math

import numpy as np

from lere.config import RadioParams, ScenarioConfig, is_integer
from lere.record import StepRecord

__all__ = ["synthetic_records"]


def _unit_rows(x: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(x, axis=1, keepdims=True)
    return np.where(n > 1e-9, x / np.maximum(n, 1e-12), 0.0)


def synthetic_records(n: int, n_uavs: int = 4, n_ues: int = 10, seed: int = 0) -> list[StepRecord]:
    """``n`` consistent :class:`StepRecord` s for (M, K) = (``n_uavs``, ``n_ues``), seeded, one episode.

    Uses the default :class:`~lere.config.ScenarioConfig` (region, d_min, radio constants; tau_p capped at K).
    """
    for name, value, lo in (("n", n, 1), ("n_uavs", n_uavs, 2), ("n_ues", n_ues, 1)):
        if not is_integer(value, lo):
            raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    # tau_p <= K: fewer pilots for tiny UE counts
    cfg = ScenarioConfig(n_uavs=n_uavs, n_ues=n_ues, radio=RadioParams(n_pilots=min(RadioParams().n_pilots, n_ues)))
    radio = cfg.radio
    rng = np.random.default_rng(seed)
    low = np.array(cfg.region_low)
    high = np.array(cfg.region_high)
    dq_max = np.array(cfg.max_displacement)
    sigma2 = radio.noise_power
    ue_pos = np.column_stack([rng.uniform(0.0, cfg.area_size[0], n_ues), rng.uniform(0.0, cfg.area_size[1], n_ues),
                              np.full(n_ues, radio.ue_height)])
    q = rng.uniform(low, high, (n_uavs, 3))
    v = _unit_rows(rng.normal(size=(n_uavs, 3))) * rng.uniform(0.0, cfg.max_initial_speed, (n_uavs, 1))
    records = []
    for t in range(n):
        q_start, v_start = q, v
        hover = t % 5 == 4  # IM-like slot: exact arrival, at rest
        q_tgt = np.clip(q_start + rng.uniform(-1.0, 1.0, (n_uavs, 3)) * dq_max, low, high)
        move = q_tgt - q_start
        displacement = np.linalg.norm(move, axis=1)
        if hover:
            q_act = q_tgt.copy()
            v_end = np.zeros((n_uavs, 3))
        else:
            err_dir = _unit_rows(rng.normal(size=(n_uavs, 3)))
            per_draw = rng.uniform(0.0, 0.6, n_uavs)
            q_act = q_tgt + err_dir * (per_draw * np.maximum(displacement, cfg.per_min_displacement))[:, None]
            # keep overshoots small (<= 3 m outside Q), as a stable controller would
            q_act = np.clip(q_act, low - 3.0, high + 3.0)
            v_end = _unit_rows(rng.normal(size=(n_uavs, 3))) * rng.uniform(0.0, 6.0, (n_uavs, 1))
        if t % 4 == 1:  # a near-collision between UAVs 0 and 1
            offset = _unit_rows(rng.normal(size=(1, 3)))[0] * rng.uniform(2.0, cfg.min_separation)
            q_act[1] = q_act[0] + offset
        position_error = np.linalg.norm(q_act - q_tgt, axis=1)
        per = position_error / np.maximum(displacement, cfg.per_min_displacement)
        start_speed = np.linalg.norm(v_start, axis=1)
        speed = np.linalg.norm(v_end, axis=1)
        aligned = (start_speed > 1e-6) & (displacement > 1e-6)
        cos_theta = np.ones(n_uavs)
        cos_theta[aligned] = np.sum(v_start[aligned] * move[aligned], axis=1) / (
            start_speed[aligned] * displacement[aligned])
        attitude = np.column_stack([rng.normal(0.0, 0.05, (n_uavs, 2)), rng.uniform(-math.pi, math.pi, n_uavs)])
        omega = rng.normal(0.0, 0.05, (n_uavs, 3))

        # channel (simplified paper model): LoS probability, excess losses, Rician factor
        diff = ue_pos[None, :, :] - q_act[:, None, :]
        dist = np.linalg.norm(diff, axis=2)
        horizontal = np.linalg.norm(diff[:, :, :2], axis=2)
        elev_deg = np.degrees(np.arctan2(q_act[:, None, 2] - radio.ue_height, horizontal))
        p_los = 1.0 / (1.0 + radio.los_a * np.exp(-radio.los_b * (elev_deg - radio.los_a)))
        fspl_db = 20.0 * np.log10(4.0 * math.pi * radio.carrier_frequency * dist / radio.speed_of_light)
        excess_db = p_los * radio.excess_loss_los_db + (1.0 - p_los) * radio.excess_loss_nlos_db
        beta = 10.0 ** (-(fspl_db + excess_db) / 10.0)
        kappa = 10.0 ** ((5.0 + 10.0 * p_los) / 10.0)

        raw = rng.uniform(0.05, 1.0, (n_uavs, n_ues))
        rho = raw / raw.sum(axis=1, keepdims=True) * rng.uniform(0.7, 1.0, (n_uavs, 1))
        p_dl = rho * radio.max_power
        tx_power = p_dl.sum(axis=1)
        n_ant = radio.n_antennas
        # Eq. (dl_sinr) structure: coherent gain N over the serving APs, non-coherent leakage elsewhere
        signal = n_ant * np.sum(np.sqrt(p_dl * beta), axis=0) ** 2
        leakage = 0.3 * np.sum(beta[:, :, None] * p_dl[:, None, :], axis=0)  # (K, L): UE k hears UE l's beam
        np.fill_diagonal(leakage, 0.0)
        interference = leakage.sum(axis=1)
        total_interference = interference + 0.2 * np.sum(p_dl * beta, axis=0)
        sinr = signal / (total_interference + sigma2)
        se = radio.prelog * np.log2(1.0 + sinr)

        bd = np.empty((n_uavs, 6))
        bd[:, 0::2] = q_act - low
        bd[:, 1::2] = high - q_act
        pair = np.linalg.norm(q_act[:, None, :] - q_act[None, :, :], axis=2)
        np.fill_diagonal(pair, np.inf)
        records.append(StepRecord(
            t=t, n_slots=n, q_start=q_start, v_start=v_start, q_tgt=q_tgt, q_act=q_act, v=v_end,
            attitude=attitude, omega=omega, position_error=position_error, displacement=displacement, per=per,
            speed=speed, start_speed=start_speed, cos_theta_v=cos_theta, ue_pos=ue_pos, distance=dist,
            beta=beta, kappa=kappa, p_los=p_los, se=se, sinr=sinr, signal=signal, interference=interference,
            total_interference=total_interference, noise_power=sigma2, rho=rho, p_dl=p_dl, tx_power=tx_power,
            boundary_distance=bd, pair_distance=pair, region_low=low, region_high=high,
            d_min=cfg.min_separation, max_speed=cfg.flight.max_speed_xy, se_mean=float(np.mean(se))))
        q, v = q_act, v_end
    return records
