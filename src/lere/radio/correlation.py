"""Steering vectors and the local-scattering spatial correlation (Section II-A, docs/design.md).

Convention (docs/design.md): ``a_n(phi) = exp(j 2 pi (d_a/lambda) n sin(phi))``, n = 0..N-1, and
``[R]_{l,n} = E[exp(j 2 pi (d_a/lambda) (l - n) sin(phi + delta))]`` with delta ~ N(0, ASD^2), so that
R -> a(phi) a(phi)^H as the ASD -> 0 (same orientation as the LoS term).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.special import jv

__all__ = ["steering_vector", "local_scattering"]


def steering_vector(azimuth: np.ndarray, n_antennas: int, spacing: float) -> np.ndarray:
    """a(phi) for every angle: shape ``azimuth.shape + (N,)``, complex128."""
    n = np.arange(n_antennas)
    return np.exp(2j * np.pi * spacing * np.sin(np.asarray(azimuth))[..., None] * n)


def local_scattering(azimuth: np.ndarray, n_antennas: int, spacing: float, asd: float) -> np.ndarray:
    """Local-scattering correlation R (Hermitian, PSD, trace N): shape ``azimuth.shape + (N, N)``.

    The first column c_m = E[exp(j z_m sin(phi + delta))], z_m = 2 pi spacing m, is evaluated exactly
    with the Jacobi-Anger expansion exp(j z sin x) = sum_n J_n(z) e^{j n x} and E[e^{j n delta}] =
    exp(-n^2 asd^2 / 2); as J_{-n} = (-1)^n J_n, the orders +-n pair into 2 cos(n phi) (n even) and
    2j sin(n phi) (n odd). The series stops where every weight J_n(z_m) e^{-n^2 asd^2 / 2} is below
    1e-17 (at the latest at the Airy-regime bound on J_n). The Toeplitz matrix is then R[l, n] = c_{l-n},
    c_{-m} = conj(c_m).
    """
    even, w_even, odd, w_odd, lag = _series(int(n_antennas), float(spacing), float(asd))
    phi = np.asarray(azimuth, dtype=float)[..., None]
    first_col = np.cos(phi * even) @ w_even + 1j * (np.sin(phi * odd) @ w_odd)  # (..., N): c_m
    return np.where(lag >= 0, first_col[..., np.abs(lag)], np.conj(first_col[..., np.abs(lag)]))


@lru_cache(maxsize=16)
def _series(n_antennas: int, spacing: float, asd: float) -> tuple[np.ndarray, ...]:
    """Even and odd orders n >= 0 with their weights (n, N) and the lags l - n: fixed per array and ASD,
    while the Bessel evaluations cost more than the rest of a slot's correlation matrices."""
    z = 2.0 * np.pi * spacing * np.arange(n_antennas)
    zmax = float(z[-1])
    n_max = int(math.ceil(zmax + 16.0 * (zmax / 2.0) ** (1.0 / 3.0) + 30.0))
    orders = np.arange(n_max + 1)
    weights = jv(orders[:, None], z[None, :]) * np.exp(-0.5 * (orders * asd) ** 2)[:, None]  # (n, N)
    weights[1:] *= 2.0
    keep = orders <= np.flatnonzero(np.abs(weights).max(axis=1) >= 1e-17).max()
    even, odd = keep & (orders % 2 == 0), keep & (orders % 2 == 1)
    lag = np.arange(n_antennas)[:, None] - np.arange(n_antennas)[None, :]
    out = (orders[even].astype(float), weights[even], orders[odd].astype(float), weights[odd], lag)
    for a in out:
        a.setflags(write=False)
    return out
