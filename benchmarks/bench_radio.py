"""Benchmark of the radio engine: channel_statistics and one downlink_se evaluation.

Beside each vectorised timing, a plain per-realization loop implementation of the same Monte Carlo
UatF computation (Section II; the loop structure of Bjornson & Sanguinetti's reference code) runs in
the same process, on the same geometry, and the ratio is printed together with both SE estimates
and the peak memory (tracemalloc) of one ``channel_statistics`` call. "normal draws alone" is the part of
``channel_statistics`` that the random stream fixes: ``standard_normal`` of the same shape, timed alone.

    python benchmarks/bench_radio.py [--quick]     (= lere bench radio)
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

from lere.config import RadioParams
from lere.radio import (
    assign_pilots,
    channel_statistics,
    channel_statistics_batch,
    downlink_se,
    geometry,
    large_scale_fading,
    local_scattering,
    los_probability,
    rician_factor,
    steering_vector,
)

TARGET_MS = 3.0
"""issue 16: channel_statistics at M=4 N=6 K=10 R=1000 on one core"""


def reference_se(uav: np.ndarray, ue: np.ndarray, params: RadioParams, realizations: int,
                 rng: np.random.Generator, rho: np.ndarray) -> np.ndarray:
    """Per-realization loops: draw g, pilots, MMSE estimates, L-MMSE precoders; average the terms."""
    m_, k_, n = len(uav), len(ue), params.n_antennas
    tau, p, sigma2 = params.n_pilots, params.ul_power, params.noise_power
    dist, elev, azim = geometry(uav, ue)
    p_los = los_probability(elev, params)
    kappa = rician_factor(dist, elev, params)
    beta = large_scale_fading(dist, p_los, params)
    pilot = assign_pilots(beta, tau)
    gbar = np.empty((m_, k_, n), complex)
    rt = np.empty((m_, k_, n, n), complex)
    for m in range(m_):
        for k in range(k_):
            gbar[m, k] = np.sqrt(kappa[m, k] / (kappa[m, k] + 1) * beta[m, k]) * \
                steering_vector(azim[m, k], n, params.antenna_spacing)
            rt[m, k] = beta[m, k] / (1 + kappa[m, k]) * \
                local_scattering(np.array([azim[m, k]]), n, params.antenna_spacing, np.radians(params.asd_deg))[0]
    psi_inv = np.empty((m_, k_, n, n), complex)
    cov = np.empty((m_, k_, n, n), complex)
    sqrt_r = np.empty((m_, k_, n, n), complex)
    for m in range(m_):
        for k in range(k_):
            psi = sum(tau * p * rt[m, i] for i in range(k_) if pilot[i] == pilot[k]) + sigma2 * np.eye(n)
            psi_inv[m, k] = np.linalg.inv(psi)
            cov[m, k] = rt[m, k] - tau * p * rt[m, k] @ psi_inv[m, k] @ rt[m, k]
            lam, vec = np.linalg.eigh(rt[m, k])
            sqrt_r[m, k] = vec @ np.diag(np.sqrt(np.clip(lam, 0, None))) @ vec.conj().T
    v_all = np.empty((realizations, m_, n, k_), complex)
    g_all = np.empty((realizations, m_, n, k_), complex)
    for r in range(realizations):
        for m in range(m_):
            w = (rng.standard_normal((k_, n)) + 1j * rng.standard_normal((k_, n))) / np.sqrt(2)
            g = np.array([gbar[m, k] + sqrt_r[m, k] @ w[k] for k in range(k_)]).T  # (N, K)
            noise = np.sqrt(tau * sigma2 / 2) * (rng.standard_normal((tau, n)) + 1j * rng.standard_normal((tau, n)))
            ghat = np.empty((n, k_), complex)
            for k in range(k_):
                y = noise[pilot[k]] + sum(tau * np.sqrt(p) * (g[:, i] - gbar[m, i])
                                          for i in range(k_) if pilot[i] == pilot[k])
                ghat[:, k] = gbar[m, k] + np.sqrt(p) * rt[m, k] @ psi_inv[m, k] @ y
            z = p * (ghat @ ghat.conj().T + cov[m].sum(axis=0)) + sigma2 * np.eye(n)
            v_all[r, m] = p * np.linalg.inv(z) @ ghat
            g_all[r, m] = g
    eta = np.sqrt(rho * params.max_power / np.mean(np.sum(np.abs(v_all) ** 2, axis=2), axis=0))  # (M, K)
    # x[r, l, k] = sum_m f_ml^H g_mk
    x = np.einsum("ml,rmnl,rmnk->rlk", eta, v_all.conj(), g_all)
    signal = np.abs(np.diagonal(x.mean(axis=0))) ** 2
    total = np.mean(np.abs(x) ** 2, axis=0).sum(axis=0)
    sinr = signal / (total - signal + sigma2)
    return params.prelog * np.log2(1 + sinr)


def _time(fn, repeat: int) -> float:
    best = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best.append(time.perf_counter() - t0)
    return float(np.median(best))


def _case(m: int, n: int, k: int, realizations: int, repeat: int, ref_realizations: int | None) -> None:
    params = RadioParams(n_antennas=n)
    rng = np.random.default_rng(0)
    uav = np.c_[rng.uniform(0, 1000, (m, 2)), rng.uniform(50, 200, m)]
    ue = np.c_[rng.uniform(0, 1000, (k, 2)), np.full(k, 1.5)]
    rho = np.full((m, k), 1.0 / k)
    channel_statistics(uav, ue, params, realizations, np.random.default_rng(1))  # warm-up
    t_stats = _time(lambda: channel_statistics(uav, ue, params, realizations, np.random.default_rng(1)), repeat)
    stats = channel_statistics(uav, ue, params, realizations, np.random.default_rng(1))
    n_rho = 2000
    t0 = time.perf_counter()
    for _ in range(n_rho):
        se = downlink_se(stats, rho)
    t_rho = (time.perf_counter() - t0) / n_rho
    tracemalloc.start()
    channel_statistics(uav, ue, params, realizations, np.random.default_rng(1))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    shape = (m, params.n_pilots, n, 2, realizations)  # what channel_statistics draws, in one chunk
    t_draw = _time(lambda: np.random.default_rng(1).standard_normal(shape), repeat)
    line = (f"M={m:2d} N={n} K={k:2d} R={realizations:5d} | channel_statistics {t_stats * 1e3:8.2f} ms "
            f"(normal draws alone {t_draw * 1e3:5.2f} ms) | downlink_se {t_rho * 1e3:6.3f} ms | "
            f"peak {peak / 2**20:6.1f} MiB | mean SE {se.mean():.4f}")
    if (m, n, k, realizations) == (4, 6, 10, 1000):
        line += f" | target <= {TARGET_MS:.0f} ms: {'met' if t_stats * 1e3 <= TARGET_MS else 'MISSED'}"
    if ref_realizations is not None:
        t0 = time.perf_counter()
        ref = reference_se(uav, ue, params, ref_realizations, np.random.default_rng(2), rho)
        t_ref = (time.perf_counter() - t0) * realizations / ref_realizations
        scaled = "" if ref_realizations == realizations else f" (scaled from R={ref_realizations})"
        line += (f"\n    plain loop {t_ref * 1e3:9.1f} ms{scaled}, ratio x{t_ref / t_stats:6.1f}, "
                 f"loop mean SE {ref.mean():.4f}")
    print(line, flush=True)


def _batch_case(n_geo: int, realizations: int, repeat: int) -> None:
    params = RadioParams()
    rng = np.random.default_rng(3)
    uav = np.concatenate([rng.uniform(0, 1000, (n_geo, 4, 2)), rng.uniform(50, 200, (n_geo, 4, 1))], axis=-1)
    ue = np.concatenate([rng.uniform(0, 1000, (n_geo, 10, 2)), np.full((n_geo, 10, 1), 1.5)], axis=-1)
    one_by_one = _time(lambda: [channel_statistics(uav[b], ue[b], params, realizations, np.random.default_rng(1))
                                for b in range(n_geo)], repeat)
    batched = _time(lambda: channel_statistics_batch(uav, ue, params, realizations, np.random.default_rng(1)), repeat)
    print(f"batch of {n_geo} geometries (M=4 N=6 K=10 R={realizations}): one by one {one_by_one * 1e3:7.2f} ms, "
          f"channel_statistics_batch {batched * 1e3:7.2f} ms, ratio x{one_by_one / batched:4.1f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions, smaller reference runs")
    args = parser.parse_args()
    repeat = 3 if args.quick else 15
    print(f"radio engine benchmark (median wall time; targets: statistics <= {TARGET_MS:.0f} ms at M=4 N=6 "
          "K=10 R=1000, new rho <= 0.2 ms)")
    for r in (200, 1000):
        _case(4, 6, 10, r, repeat, r if not args.quick else min(r, 200))
    for r in (200, 1000):
        _case(16, 8, 40, r, max(1, repeat // 3), None if args.quick else 50)
    _batch_case(8, 200, repeat)


if __name__ == "__main__":
    main()
