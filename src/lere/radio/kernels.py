"""Compiled kernel of the Monte Carlo loop: estimates, precoders and the UatF moments in one pass.

Array code only (STYLE habit 3). The readable numpy form, used as the reference in the tests, is::

    y = psi_sqrt @ w                      # centred pilot observations, w white CN(0, I)
    ghat = estimates_from_observations(y, gbar, estimator, pilot)          # (A, r, N, K)
    v = PRECODERS[name](ghat, z_const, p)                                  # (A, r, N, K)
    x = v^H ghat                                                           # x[a, r, l, k]
    mean += x.sum(r);  power += |x|^2.sum(r);  outer[a, l] += sum_r v_l v_l^H

Here ``mix[a, k] = estimator[a, k] @ psi_sqrt[a, w_k]`` maps the white draw of UE k's pilot straight
to its estimate. Both precoders have the form v_l = W ghat_l with W Hermitian (MR: W = I; L-MMSE:
W = p Z^{-1}), so x = ghat^H W ghat is Hermitian and only its upper triangle is computed. Fusing
the steps keeps every per-realization matrix in cache and avoids numpy's per-matrix overhead on
tiny solves.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["KERNEL_PRECODERS", "accumulate_moments"]

KERNEL_PRECODERS = {"mr": 0, "lmmse": 1}
"""precoder name -> kernel branch"""


@numba.njit(cache=True)
def _cholesky_solve(z: np.ndarray, b: np.ndarray, low: np.ndarray, out: np.ndarray) -> None:
    """out = z^{-1} b for Hermitian positive-definite z (N x N) and b (N x K), via z = L L^H."""
    n = z.shape[0]
    for j in range(n):
        d = z[j, j].real
        for s in range(j):
            d -= low[j, s].real ** 2 + low[j, s].imag ** 2
        d = np.sqrt(d)
        low[j, j] = d
        for i in range(j + 1, n):
            acc = z[i, j]
            for s in range(j):
                acc -= low[i, s] * np.conj(low[j, s])
            low[i, j] = acc / d
    for c in range(b.shape[1]):
        for i in range(n):  # L w = b
            acc = b[i, c]
            for s in range(i):
                acc -= low[i, s] * out[s, c]
            out[i, c] = acc / low[i, i].real
        for i in range(n - 1, -1, -1):  # L^H x = w
            acc = out[i, c]
            for s in range(i + 1, n):
                acc -= np.conj(low[s, i]) * out[s, c]
            out[i, c] = acc / low[i, i].real


@numba.njit(cache=True)
def accumulate_moments(w: np.ndarray, gbar: np.ndarray, mix: np.ndarray, pilot: np.ndarray,
                       z_const: np.ndarray, ul_power: float, kind: int, mean: np.ndarray, power: np.ndarray,
                       outer: np.ndarray) -> None:
    """Add the sums over the white draws w (A, r, tau_p, N) to mean, power (A,K,K) and outer (A,K,N,N).

    Only the upper triangles (l <= k of mean/power, j <= i of outer) are accumulated; the caller
    completes them by Hermitian symmetry.
    """
    n_ap, count, _, n = w.shape
    n_ue = gbar.shape[1]
    ghat = np.empty((n, n_ue), dtype=np.complex128)
    v = np.empty((n, n_ue), dtype=np.complex128)
    z = np.empty((n, n), dtype=np.complex128)
    low = np.zeros((n, n), dtype=np.complex128)
    for a in range(n_ap):
        for r in range(count):
            for k in range(n_ue):  # Eq. (mmse_estimator)
                t = pilot[a, k]
                for i in range(n):
                    acc = gbar[a, k, i]
                    for j in range(n):
                        acc += mix[a, k, i, j] * w[a, r, t, j]
                    ghat[i, k] = acc
            if kind == 1:  # Eq. (lmmse): v = p (p ghat ghat^H + p sum_l C_l + sigma^2 I)^{-1} ghat
                for i in range(n):
                    for j in range(i + 1):
                        acc = z_const[a, i, j]
                        for k in range(n_ue):
                            acc += ul_power * ghat[i, k] * np.conj(ghat[j, k])
                        z[i, j] = acc
                        z[j, i] = np.conj(acc)
                _cholesky_solve(z, ghat, low, v)
                for i in range(n):
                    for k in range(n_ue):
                        v[i, k] *= ul_power
            else:  # maximum ratio
                v[:, :] = ghat
            for l in range(n_ue):
                for k in range(l, n_ue):
                    acc = 0j
                    for i in range(n):
                        acc += np.conj(v[i, l]) * ghat[i, k]
                    mean[a, l, k] += acc
                    power[a, l, k] += acc.real ** 2 + acc.imag ** 2
                for i in range(n):
                    vi = v[i, l]
                    for j in range(i + 1):
                        outer[a, l, i, j] += vi * np.conj(v[j, l])
