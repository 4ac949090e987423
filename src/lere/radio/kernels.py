"""Compiled kernel of the Monte Carlo loop: estimates, precoders and the UatF moments in one pass.

Array code only (STYLE habit 3). The readable numpy form, used as the reference in the tests, is::

    y = psi_sqrt @ w                      # centred pilot observations, w white CN(0, I)
    ghat = estimates_from_observations(y, gbar, estimator, pilot)          # (A, r, N, K)
    v = PRECODERS[name](ghat, z_const, p)                                  # (A, r, N, K)
    x = v^H ghat                                                           # x[a, r, l, k]
    mean += x.sum(r);  power += |x|^2.sum(r);  outer[a, l] += sum_r v_l v_l^H

Here ``mix[a, k] = sqrt(1/2) estimator[a, k] @ psi_sqrt[a, w_k]`` maps the white draw of UE k's
pilot straight to its estimate. Both precoders have the form v_l = W ghat_l with W Hermitian (MR: W = I; L-MMSE:
W = p Z^{-1}), so x = ghat^H W ghat is Hermitian and only its upper triangle is computed. Fusing
the steps keeps every per-realization matrix in cache and avoids numpy's per-matrix overhead on
tiny solves; running the inner loops over a block of realizations makes them SIMD lanes.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["KERNEL_PRECODERS", "accumulate_moments"]

KERNEL_PRECODERS = {"mr": 0, "lmmse": 1}
"""precoder name -> kernel branch"""


_BLOCK = 64
"""realizations processed side by side: every inner loop runs over this many SIMD lanes"""


@numba.njit(cache=True, fastmath={"reassoc", "contract", "nsz"})
def accumulate_moments(w: np.ndarray, gbar: np.ndarray, mix: np.ndarray, pilot: np.ndarray,
                       z_const: np.ndarray, ul_power: float, kind: int, mean: np.ndarray, power: np.ndarray,
                       outer: np.ndarray) -> None:
    """Add the sums over the white draws to mean, power (A,K,K) and outer (A,K,N,N).

    ``w`` (A, tau_p, N, 2, r) holds the real and imaginary parts of the draws, realizations last.
    Realizations are processed in blocks of ``_BLOCK`` lanes with real arithmetic (SIMD-friendly
    structure of arrays); the per-lane Cholesky solve is the textbook one. Only the upper triangles
    (l <= k of mean/power, j <= i of outer) are accumulated; the caller completes them.
    """
    n_ap, _, n, _, count = w.shape
    n_ue = gbar.shape[1]
    nb = _BLOCK
    gr = np.empty((n, n_ue, nb))
    gi = np.empty((n, n_ue, nb))
    vr = np.empty((n, n_ue, nb))
    vi = np.empty((n, n_ue, nb))
    zr = np.empty((n, n, nb))
    zi = np.empty((n, n, nb))
    inv_d = np.empty((n, nb))
    xr = np.empty(nb)
    xi = np.empty(nb)
    for a in range(n_ap):
        for start in range(0, count, nb):
            m = min(nb, count - start)
            for k in range(n_ue):  # Eq. (mmse_estimator): ghat = gbar + mix w_{pilot}
                t = pilot[a, k]
                for i in range(n):
                    g0 = gbar[a, k, i]
                    for b in range(m):
                        gr[i, k, b] = g0.real
                        gi[i, k, b] = g0.imag
                    for j in range(n):
                        cr, ci = mix[a, k, i, j].real, mix[a, k, i, j].imag
                        for b in range(m):
                            wr, wi = w[a, t, j, 0, start + b], w[a, t, j, 1, start + b]
                            gr[i, k, b] += cr * wr - ci * wi
                            gi[i, k, b] += cr * wi + ci * wr
            if kind == 1:
                # Eq. (lmmse): Z = p ghat ghat^H + z_const (lower triangle), Z = L L^H in place,
                # v = p Z^{-1} ghat by forward and back substitution
                for i in range(n):
                    for j in range(i + 1):
                        for b in range(m):
                            zr[i, j, b] = z_const[a, i, j].real
                            zi[i, j, b] = z_const[a, i, j].imag
                        for k in range(n_ue):
                            for b in range(m):
                                zr[i, j, b] += ul_power * (gr[i, k, b] * gr[j, k, b] + gi[i, k, b] * gi[j, k, b])
                                zi[i, j, b] += ul_power * (gi[i, k, b] * gr[j, k, b] - gr[i, k, b] * gi[j, k, b])
                for j in range(n):
                    for s in range(j):
                        for b in range(m):
                            zr[j, j, b] -= zr[j, s, b] * zr[j, s, b] + zi[j, s, b] * zi[j, s, b]
                    for b in range(m):
                        d = np.sqrt(zr[j, j, b])
                        zr[j, j, b] = d
                        inv_d[j, b] = 1.0 / d
                    for i in range(j + 1, n):
                        for s in range(j):  # Z_ij -= L_is conj(L_js)
                            for b in range(m):
                                zr[i, j, b] -= zr[i, s, b] * zr[j, s, b] + zi[i, s, b] * zi[j, s, b]
                                zi[i, j, b] -= zi[i, s, b] * zr[j, s, b] - zr[i, s, b] * zi[j, s, b]
                        for b in range(m):
                            zr[i, j, b] *= inv_d[j, b]
                            zi[i, j, b] *= inv_d[j, b]
                for k in range(n_ue):
                    for i in range(n):  # L u = ghat
                        for b in range(m):
                            vr[i, k, b] = gr[i, k, b]
                            vi[i, k, b] = gi[i, k, b]
                        for s in range(i):
                            for b in range(m):
                                vr[i, k, b] -= zr[i, s, b] * vr[s, k, b] - zi[i, s, b] * vi[s, k, b]
                                vi[i, k, b] -= zr[i, s, b] * vi[s, k, b] + zi[i, s, b] * vr[s, k, b]
                        for b in range(m):
                            vr[i, k, b] *= inv_d[i, b]
                            vi[i, k, b] *= inv_d[i, b]
                    for i in range(n - 1, -1, -1):  # L^H x = u, then v = p x
                        for s in range(i + 1, n):  # u_i -= conj(L_si) x_s
                            for b in range(m):
                                vr[i, k, b] -= zr[s, i, b] * vr[s, k, b] + zi[s, i, b] * vi[s, k, b]
                                vi[i, k, b] -= zr[s, i, b] * vi[s, k, b] - zi[s, i, b] * vr[s, k, b]
                        for b in range(m):
                            vr[i, k, b] *= inv_d[i, b]
                            vi[i, k, b] *= inv_d[i, b]
                for i in range(n):
                    for k in range(n_ue):
                        for b in range(m):
                            vr[i, k, b] *= ul_power
                            vi[i, k, b] *= ul_power
            else:  # maximum ratio: v = ghat
                vr[:, :, :m] = gr[:, :, :m]
                vi[:, :, :m] = gi[:, :, :m]
            for l in range(n_ue):
                for k in range(l, n_ue):  # x_lk = v_l^H ghat_k per lane
                    for b in range(m):
                        xr[b] = 0.0
                        xi[b] = 0.0
                    for i in range(n):
                        for b in range(m):
                            xr[b] += vr[i, l, b] * gr[i, k, b] + vi[i, l, b] * gi[i, k, b]
                            xi[b] += vr[i, l, b] * gi[i, k, b] - vi[i, l, b] * gr[i, k, b]
                    sr = 0.0
                    si = 0.0
                    sp = 0.0
                    for b in range(m):
                        sr += xr[b]
                        si += xi[b]
                        sp += xr[b] * xr[b] + xi[b] * xi[b]
                    mean[a, l, k] += complex(sr, si)
                    power[a, l, k] += sp
                for i in range(n):
                    for j in range(i + 1):  # v_i conj(v_j)
                        sr = 0.0
                        si = 0.0
                        for b in range(m):
                            sr += vr[i, l, b] * vr[j, l, b] + vi[i, l, b] * vi[j, l, b]
                            si += vi[i, l, b] * vr[j, l, b] - vr[i, l, b] * vi[j, l, b]
                        outer[a, l, i, j] += complex(sr, si)
