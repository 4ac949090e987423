"""Monte Carlo UatF downlink SE (Section II-C): channel statistics once per geometry, any rho cheaply.

With f_mk = eta_mk v_mk, eta_mk = sqrt(p_mk / E||v_mk||^2) and channels independent across APs,
every expectation of Eq. (dl_sinr) factors over APs:

    E{|sum_m f_ml^H g_mk|^2} = |sum_m eta_ml E{v_ml^H g_mk}|^2 + sum_m eta_ml^2 Var{v_ml^H g_mk},

a quadratic form in the per-AP amplitudes sqrt(p_ml). ``channel_statistics`` estimates
E{v_ml^H g_mk}, Var{v_ml^H g_mk} and E||v_ml||^2 by Monte Carlo with the same draws for all three
(common random numbers) and ``downlink_terms`` evaluates the SINR for any rho in O(M K^2).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lere.config import RadioParams, is_integer
from lere.radio.correlation import local_scattering, steering_vector
from lere.radio.estimation import los_mean
from lere.radio.kernels import KERNEL_PRECODERS, accumulate_moments, estimation_terms, finish_moments
from lere.radio.geometry import geometry, large_scale_fading, los_probability, rician_factor
from lere.radio.pilots import assign_pilots
from lere.radio.precoding import get_precoder

__all__ = ["ChannelStats", "DownlinkTerms", "channel_statistics", "channel_statistics_batch",
           "downlink_terms", "downlink_se", "RHO_TOLERANCE"]

RHO_TOLERANCE = 1e-9
"""Slack allowed on the per-AP power budget sum_k rho_mk <= 1."""

_CHUNK_ELEMENTS = 1 << 20
"""Complex pilot-observation entries drawn at once (16 MB)."""


@dataclass(frozen=True)
class ChannelStats:
    """Channel statistics of one geometry: large-scale quantities and the UatF second-order terms.

    Shapes: M UAVs, K UEs, N antennas. Arrays are read-only. ``gain[m, l, k]`` and
    ``gain_var[m, l, k]`` are normalised by E||v_ml||^2, so that with amplitudes
    a_ml = sqrt(p_ml^dl) the SINR terms are sum_m a_ml gain[m,l,k] and sum_m a_ml^2 gain_var[m,l,k].
    """

    distance: np.ndarray
    """(M,K) d_mk [m]"""
    elevation: np.ndarray
    """(M,K) alpha_mk [rad]"""
    azimuth: np.ndarray
    """(M,K) phi_mk [rad], from the world x axis"""
    p_los: np.ndarray
    """(M,K) P_LoS,mk"""
    kappa: np.ndarray
    """(M,K) Rician factor kappa_mk (linear)"""
    beta: np.ndarray
    """(M,K) large-scale fading gain beta_mk (linear)"""
    pilot: np.ndarray
    """(K,) pilot index w_k in 0..tau_p-1"""
    los_mean: np.ndarray
    """(M,K,N) gbar_mk [sqrt(W)-normalised channel units]"""
    nlos_cov: np.ndarray
    """(M,K,N,N) Rtilde_mk = beta/(1+kappa) R_NLoS"""
    error_cov: np.ndarray
    """(M,K,N,N) C_mk, covariance of the MMSE estimation error"""
    precoder_norm: np.ndarray
    """(M,K) E||v_mk||^2 (Monte Carlo)"""
    gain: np.ndarray
    """(M,K,K) complex: E{v_ml^H g_mk} / sqrt(E||v_ml||^2), index [m, l, k]"""
    gain_var: np.ndarray
    """(M,K,K): Var{v_ml^H g_mk} / E||v_ml||^2, index [m, l, k]"""
    gain_lkm: np.ndarray
    """(K,K,M) complex: ``gain`` laid out [l, k, m] (contiguous) so one rho is a batched mat-vec"""
    noise_power: float
    """sigma^2 [W]"""
    prelog: float
    """(tau_c - tau_p) / tau_c"""
    max_power: float
    """p_m: DL power budget per UAV [W]"""
    realizations: int
    """Monte Carlo channel realizations used"""
    precoder: str
    """precoder name (key of lere.radio.PRECODERS)"""

    @property
    def n_uavs(self) -> int:
        return self.beta.shape[0]

    @property
    def n_ues(self) -> int:
        return self.beta.shape[1]


@dataclass(frozen=True)
class DownlinkTerms:
    """UatF downlink terms of Eq. (dl_sinr) for one power allocation; powers in watts."""

    se: np.ndarray
    """(K,) S_k^dl [bit/s/Hz]"""
    sinr: np.ndarray
    """(K,) effective SINR (linear)"""
    signal: np.ndarray
    """(K,) |sum_m E{f_mk^H g_mk}|^2 [W]"""
    interference: np.ndarray
    """(K,) I_k = sum_{l != k} E{|sum_m f_ml^H g_mk|^2} [W]"""
    coherent_interference: np.ndarray
    """(K,) sum_{l != k} |sum_m E{f_ml^H g_mk}|^2 [W], the mean (coherent) part of I_k"""
    gain_uncertainty: np.ndarray
    """(K,) E{|sum_m f_mk^H g_mk|^2} - signal: beamforming-gain uncertainty [W]"""
    total_interference: np.ndarray
    """(K,) interference + gain_uncertainty: all non-noise denominator terms [W]"""
    tx_power: np.ndarray
    """(M,) sum_k E||f_mk||^2 = sum_k rho_mk p_m [W]"""
    noise_power: float
    """sigma^2 [W]"""


# ----------------------------------------------------------------------------------------------
# input checks
# ----------------------------------------------------------------------------------------------
def _positions(name: str, value: object, dims: tuple[int, ...], batched: bool) -> np.ndarray:
    arr = np.asarray(value, dtype=float) if not isinstance(value, np.ndarray) else value.astype(float)
    want = 3 if batched else 2
    if arr.ndim != want or arr.shape[-1] not in dims or arr.shape[-2] < 1:
        lead = "(B, n, " if batched else "(n, "
        raise ValueError(f"{name} must have shape {lead}{' or '.join(map(str, dims))}) with n >= 1, "
                         f"got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def _check_inputs(uav: np.ndarray, ue: np.ndarray, params: RadioParams, realizations: object,
                  rng: object, area: tuple[float, float] | None) -> np.ndarray:
    """Validate everything but positions' shapes; return ue positions with their height filled in."""
    if not isinstance(params, RadioParams):
        raise ValueError(f"params must be a lere.config.RadioParams, got {type(params).__name__}")
    if not is_integer(realizations, 1):
        raise ValueError(f"realizations must be an integer >= 1, got {realizations!r}")
    if isinstance(rng, (list, tuple)):
        if len(rng) != uav.shape[0] or not all(isinstance(g, np.random.Generator) for g in rng):
            raise ValueError(f"rng must be a numpy.random.Generator or a sequence of {uav.shape[0]} of them "
                             f"(one per geometry), got {len(rng)} item(s)")
    elif not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    n_ues = ue.shape[-2]
    if params.n_pilots > n_ues:
        raise ValueError(f"params.n_pilots = {params.n_pilots} must be in [1, K] with K = {n_ues} UEs")
    if ue.shape[-1] == 2:
        ue = np.concatenate([ue, np.full(ue.shape[:-1] + (1,), params.ue_height)], axis=-1)
    if area is not None:
        if len(area) != 2 or not all(np.isfinite(v) and v > 0 for v in area):
            raise ValueError(f"area must be None or two positive finite side lengths (ax, ay) [m], got {area!r}")
        ax, ay = (float(v) for v in area)
        inside = (ue[..., 0] >= 0.0) & (ue[..., 0] <= ax) & (ue[..., 1] >= 0.0) & (ue[..., 1] <= ay)
        if not np.all(inside):
            bad = np.argwhere(~inside)[0].tolist()
            raise ValueError(f"ue_pos{bad} = {ue[tuple(bad)][:2].tolist()} lies outside the service area "
                             f"[0, {ax}] x [0, {ay}] m")
    if ue[..., 2].min() < 0.0:
        raise ValueError("ue_pos heights must be >= 0 m")
    low = uav[..., 2] <= ue[..., 2].max(axis=-1, keepdims=True)
    if np.any(low):
        bad = np.argwhere(low)[0].tolist()
        raise ValueError(f"uav_pos{bad} has height {uav[tuple(bad)][2]} m, at or below the UE height "
                         f"{ue[..., 2].max()} m; UAVs must fly above the UEs")
    return ue


def _check_rho(stats: ChannelStats, rho: object) -> np.ndarray:
    if not isinstance(stats, ChannelStats):
        raise ValueError(f"stats must be a ChannelStats from channel_statistics, got {type(stats).__name__}")
    arr = np.asarray(rho, dtype=float)
    shape = stats.beta.shape
    if arr.shape != shape:
        raise ValueError(f"rho must have shape (M, K) = {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("rho must be finite (no NaN or inf)")
    if arr.min() < 0.0:
        raise ValueError(f"rho must be >= 0, got min {arr.min()!r}")
    rows = arr.sum(axis=1)
    if rows.max() > 1.0 + RHO_TOLERANCE:
        m = int(np.argmax(rows))
        raise ValueError(f"rho row sums must be <= 1 (power budget); row {m} sums to {rows[m]!r}")
    return arr


# ----------------------------------------------------------------------------------------------
# statistics
# ----------------------------------------------------------------------------------------------
def _draws(rng: np.random.Generator | list[np.random.Generator], shape: tuple[int, ...]) -> np.ndarray:
    """White normals (A, tau_p, N, 2, count): from the one ``rng``, or from geometry b's own generator
    for its block of A / B APs, exactly what a lone call with that generator draws for the same chunk."""
    if isinstance(rng, np.random.Generator):
        return rng.standard_normal(shape)
    per_geo = (shape[0] // len(rng),) + shape[1:]
    return np.concatenate([g.standard_normal(per_geo) for g in rng])


def _second_order(rng: np.random.Generator | list[np.random.Generator], gbar: np.ndarray, rtilde: np.ndarray,
                  pilot: np.ndarray, params: RadioParams, realizations: int, precoder: str
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Error covariance, E||v||^2 (A,K) and the normalised gain and gain_var (A,K,K) of ``ChannelStats``.

    g_k = ghat_k + e_k with the error e_k ~ CN(0, C_k) independent of every estimate (orthogonality
    of the MMSE estimator, jointly Gaussian), hence of every precoder. So E{v_l^H e_k} = 0 and
    E|v_l^H g_k|^2 = E|v_l^H ghat_k|^2 + tr(C_k E{v_l v_l^H}): the error is integrated out exactly
    and only the estimates are drawn (lower variance, fewer draws).
    """
    get_precoder(precoder)
    kind = KERNEL_PRECODERS[precoder]
    n_ap, n_ue, n = gbar.shape
    tau, p, sigma2 = params.n_pilots, params.ul_power, params.noise_power
    pilot_c = np.ascontiguousarray(pilot, dtype=np.int64)
    mix, error_cov, z_const = estimation_terms(np.ascontiguousarray(rtilde), pilot_c, tau, p, sigma2)
    # Per-geometry generators keep a lone call's chunks (A / B APs), so every geometry draws the same numbers
    # in the same order as alone; the kernel treats each AP on its own, so its sums are the lone call's too.
    per_chunk = n_ap if isinstance(rng, np.random.Generator) else n_ap // len(rng)
    chunk = max(1, min(realizations, _CHUNK_ELEMENTS // (per_chunk * tau * n)))
    gbar_c = np.ascontiguousarray(gbar)
    mean = np.zeros((n_ap, n_ue, n_ue), dtype=complex)
    power = np.zeros((n_ap, n_ue, n_ue))
    outer = np.zeros((n_ap, n_ue, n, n), dtype=complex)
    done = 0
    while done < realizations:
        count = min(chunk, realizations - done)
        w = _draws(rng, (n_ap, tau, n, 2, count))  # real, imaginary parts; realizations last
        accumulate_moments(w, gbar_c, mix, pilot_c, z_const, p, kind, mean, power, outer)
        done += count
    return (error_cov, *finish_moments(mean, power, outer, error_cov, realizations))


def _readonly(**arrays: np.ndarray) -> dict[str, np.ndarray]:
    for a in arrays.values():
        a.setflags(write=False)
    return arrays


def _statistics(uav: np.ndarray, ue: np.ndarray, params: RadioParams, realizations: int,
                rng: np.random.Generator | list[np.random.Generator], precoder: str) -> list[ChannelStats]:
    """Statistics of B geometries (uav (B,M,3), ue (B,K,3)) computed as one stack of B*M APs."""
    get_precoder(precoder)
    n_geo, n_uav, _ = uav.shape
    n_ue = ue.shape[1]
    n = params.n_antennas
    dist, elev, azim = (np.stack(a) for a in zip(*(geometry(uav[b], ue[b]) for b in range(n_geo))))
    p_los = los_probability(elev, params)
    kappa = rician_factor(dist, elev, params)
    beta = large_scale_fading(dist, p_los, params)
    pilot = np.stack([assign_pilots(beta[b], params.n_pilots) for b in range(n_geo)])  # (B, K)
    flat = (n_geo * n_uav, n_ue)
    steer = steering_vector(azim.reshape(flat), n, params.antenna_spacing)
    gbar = los_mean(beta.reshape(flat), kappa.reshape(flat), steer)
    r_nlos = local_scattering(azim.reshape(flat), n, params.antenna_spacing, np.radians(params.asd_deg))
    rtilde = (beta / (1.0 + kappa)).reshape(flat)[..., None, None] * r_nlos  # Eq. (nlos)
    pilot_ap = np.repeat(pilot, n_uav, axis=0)
    # gain, gain_var normalised by E||v_ml||^2 so that amplitudes sqrt(p_ml) enter directly
    error_cov, vnorm, gain, gain_var = _second_order(rng, gbar, rtilde, pilot_ap, params, realizations, precoder)
    out = []
    for b in range(n_geo):
        s = slice(b * n_uav, (b + 1) * n_uav)
        arrays = _readonly(
            distance=dist[b], elevation=elev[b], azimuth=azim[b], p_los=p_los[b], kappa=kappa[b], beta=beta[b],
            pilot=pilot[b].copy(), los_mean=gbar[s].copy(), nlos_cov=rtilde[s].copy(),
            error_cov=error_cov[s].copy(), precoder_norm=vnorm[s].copy(), gain=gain[s].copy(),
            gain_var=gain_var[s].copy(), gain_lkm=np.ascontiguousarray(np.transpose(gain[s], (1, 2, 0))))
        out.append(ChannelStats(**arrays, noise_power=params.noise_power, prelog=params.prelog,
                                max_power=params.max_power, realizations=int(realizations), precoder=precoder))
    return out


def channel_statistics(uav_pos: np.ndarray, ue_pos: np.ndarray, params: RadioParams, realizations: int,
                       rng: np.random.Generator, precoder: str = "lmmse",
                       area: tuple[float, float] | None = (1000.0, 1000.0)) -> ChannelStats:
    """Channel statistics of one geometry: the expensive part, computed once per slot.

    uav_pos (M,3) realized UAV positions [m] (may lie slightly outside Q); ue_pos (K,3) (or (K,2), the
    height then being ``params.ue_height``); ``realizations`` Monte Carlo draws from ``rng``;
    ``precoder`` a key of ``PRECODERS``; ``area`` = (ax, ay) the service area the UEs must lie in
    (None skips the check). Raises ValueError naming the offending argument.
    """
    uav = _positions("uav_pos", uav_pos, (3,), batched=False)
    ue = _positions("ue_pos", ue_pos, (2, 3), batched=False)
    ue = _check_inputs(uav[None], ue[None], params, realizations, rng, area)[0]
    return _statistics(uav[None], ue[None], params, int(realizations), rng, precoder)[0]


def channel_statistics_batch(uav_pos: np.ndarray, ue_pos: np.ndarray, params: RadioParams, realizations: int,
                             rng: np.random.Generator | Sequence[np.random.Generator], precoder: str = "lmmse",
                             area: tuple[float, float] | None = (1000.0, 1000.0)) -> list[ChannelStats]:
    """``channel_statistics`` for B geometries at once: uav_pos (B,M,3), ue_pos (B,K,3) or (B,K,2).

    The B*M APs are independent, so they are stacked into one vectorised pass (amortises the
    per-call overhead when many small geometries are evaluated, e.g. parallel environments).
    ``rng``: one Generator for all geometries, or a sequence of B Generators, geometry b drawing from
    ``rng[b]`` exactly what ``channel_statistics`` draws from it, so that the results equal B lone calls
    (parallel environments that keep the random streams each would have alone).
    """
    uav = _positions("uav_pos", uav_pos, (3,), batched=True)
    ue = _positions("ue_pos", ue_pos, (2, 3), batched=True)
    if uav.shape[0] != ue.shape[0]:
        raise ValueError(f"uav_pos and ue_pos must have the same batch size, got {uav.shape[0]} and {ue.shape[0]}")
    rng = list(rng) if isinstance(rng, Sequence) else rng
    ue = _check_inputs(uav, ue, params, realizations, rng, area)
    return _statistics(uav, ue, params, int(realizations), rng, precoder)


# ----------------------------------------------------------------------------------------------
# any rho, cheaply
# ----------------------------------------------------------------------------------------------
def downlink_terms(stats: ChannelStats, rho: np.ndarray) -> DownlinkTerms:
    """All terms of Eq. (dl_sinr) for the power allocation rho (M,K): p_mk^dl = rho_mk p_m."""
    rho = _check_rho(stats, rho)
    amp = np.sqrt(rho * stats.max_power)  # a_ml = sqrt(p_ml^dl)
    coherent = (stats.gain_lkm @ amp.T[:, :, None])[..., 0]  # sum_m E{f_ml^H g_mk}, (l, k)
    coherent_power = coherent.real ** 2 + coherent.imag ** 2
    spread = np.einsum("ml,mlk->lk", amp * amp, stats.gain_var)  # sum_m Var{f_ml^H g_mk}
    signal = np.diagonal(coherent_power).copy()
    uncertainty = np.diagonal(spread).copy()
    cross = coherent_power + spread
    np.fill_diagonal(cross, 0.0)
    interference = cross.sum(axis=0)
    coherent_power_off = coherent_power.sum(axis=0) - signal
    total = interference + uncertainty
    sinr = signal / (total + stats.noise_power)
    se = stats.prelog * np.log2(1.0 + sinr)
    return DownlinkTerms(se=se, sinr=sinr, signal=signal, interference=interference,
                         coherent_interference=np.maximum(coherent_power_off, 0.0), gain_uncertainty=uncertainty,
                         total_interference=total, tx_power=rho.sum(axis=1) * stats.max_power,
                         noise_power=stats.noise_power)


def downlink_se(stats: ChannelStats, rho: np.ndarray) -> np.ndarray:
    """Per-UE UatF downlink SE (K,) [bit/s/Hz] for the power allocation rho (M,K)."""
    return downlink_terms(stats, rho).se
