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

Every lane loop runs over 1-D rows of a few scratch arrays, re and im parts side by side in one array,
and sums two or three terms a pass: LLVM vectorises a loop only when a handful of run-time overlap
checks between the arrays it touches suffice, and each pass loads and stores its accumulator once.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["KERNEL_PRECODERS", "accumulate_moments", "estimation_terms", "finish_moments"]

KERNEL_PRECODERS = {"mr": 0, "lmmse": 1}
"""precoder name -> kernel branch"""


_BLOCK = 64
"""realizations processed side by side: every inner loop runs over this many SIMD lanes"""


@numba.njit(cache=True, error_model="numpy", fastmath={"reassoc", "contract", "nsz"})
def accumulate_moments(w: np.ndarray, gbar: np.ndarray, mix: np.ndarray, pilot: np.ndarray,
                       z_const: np.ndarray, ul_power: float, kind: int, mean: np.ndarray, power: np.ndarray,
                       outer: np.ndarray) -> None:
    """Add the sums over the white draws to mean, power (A,K,K) and outer (A,K,N,N).

    ``w`` (A, tau_p, N, 2, r) holds the real and imaginary parts of the draws, realizations last.
    Realizations are processed in blocks of ``_BLOCK`` lanes with real arithmetic (SIMD-friendly
    structure of arrays); the per-lane Cholesky solve is the textbook one. Only the upper triangles
    (l <= k of mean/power, j <= i of outer) are accumulated; ``finish_moments`` completes them.
    """
    n_ap, _, n, _, count = w.shape
    n_ue = gbar.shape[1]
    nb = _BLOCK
    n_pad = -(-n // 3) * 3  # x_lk sums three antennas per pass over the lanes; zero rows pad n
    g = np.zeros((n_pad, n_ue, 2, nb))
    v = np.zeros((n_pad, n_ue, 2, nb))
    z = np.empty((n, n, 2, nb))
    inv_d = np.empty((n, nb))
    x = np.empty((2, nb))
    for a in range(n_ap):
        for start in range(0, count, nb):
            m = min(nb, count - start)
            stop = start + m
            for k in range(n_ue):  # Eq. (mmse_estimator): ghat = gbar + mix w_{pilot}, three antennas a pass
                t = pilot[a, k]
                for i in range(n):
                    g0 = gbar[a, k, i]
                    g_r, g_i = g[i, k, 0], g[i, k, 1]
                    for b in range(m):
                        g_r[b] = g0.real
                        g_i[b] = g0.imag
                    for j in range(0, n - 2, 3):
                        c0, c1, c2 = mix[a, k, i, j], mix[a, k, i, j + 1], mix[a, k, i, j + 2]
                        w0r, w0i = w[a, t, j, 0, start:stop], w[a, t, j, 1, start:stop]
                        w1r, w1i = w[a, t, j + 1, 0, start:stop], w[a, t, j + 1, 1, start:stop]
                        w2r, w2i = w[a, t, j + 2, 0, start:stop], w[a, t, j + 2, 1, start:stop]
                        for b in range(m):
                            g_r[b] += (c0.real * w0r[b] - c0.imag * w0i[b] + c1.real * w1r[b] - c1.imag * w1i[b]
                                       + c2.real * w2r[b] - c2.imag * w2i[b])
                            g_i[b] += (c0.real * w0i[b] + c0.imag * w0r[b] + c1.real * w1i[b] + c1.imag * w1r[b]
                                       + c2.real * w2i[b] + c2.imag * w2r[b])
                    for j in range(n - n % 3, n):
                        c0 = mix[a, k, i, j]
                        w0r, w0i = w[a, t, j, 0, start:stop], w[a, t, j, 1, start:stop]
                        for b in range(m):
                            g_r[b] += c0.real * w0r[b] - c0.imag * w0i[b]
                            g_i[b] += c0.real * w0i[b] + c0.imag * w0r[b]
            if kind == 1:
                # Eq. (lmmse): Z = p ghat ghat^H + z_const (lower triangle), Z = L L^H in place,
                # v = p Z^{-1} ghat by forward and back substitution
                for i in range(n):
                    for j in range(i + 1):
                        z_r, z_i = z[i, j, 0], z[i, j, 1]
                        c0 = z_const[a, i, j]
                        for b in range(m):
                            z_r[b] = c0.real
                            z_i[b] = c0.imag
                        for k in range(0, n_ue - 1, 2):  # two UEs a pass over the lanes
                            ar, ai, br, bi = g[i, k, 0], g[i, k, 1], g[j, k, 0], g[j, k, 1]
                            cr, ci, dr, di = g[i, k + 1, 0], g[i, k + 1, 1], g[j, k + 1, 0], g[j, k + 1, 1]
                            for b in range(m):
                                z_r[b] += ul_power * (ar[b] * br[b] + ai[b] * bi[b] + cr[b] * dr[b] + ci[b] * di[b])
                                z_i[b] += ul_power * (ai[b] * br[b] - ar[b] * bi[b] + ci[b] * dr[b] - cr[b] * di[b])
                        if n_ue % 2 == 1:
                            ar, ai, br, bi = g[i, n_ue - 1, 0], g[i, n_ue - 1, 1], g[j, n_ue - 1, 0], g[j, n_ue - 1, 1]
                            for b in range(m):
                                z_r[b] += ul_power * (ar[b] * br[b] + ai[b] * bi[b])
                                z_i[b] += ul_power * (ai[b] * br[b] - ar[b] * bi[b])
                for j in range(n):
                    d_r = z[j, j, 0]
                    for s in range(j):
                        ar, ai = z[j, s, 0], z[j, s, 1]
                        for b in range(m):
                            d_r[b] -= ar[b] * ar[b] + ai[b] * ai[b]
                    inv = inv_d[j]
                    for b in range(m):
                        d = np.sqrt(d_r[b])
                        d_r[b] = d
                        inv[b] = 1.0 / d
                    for i in range(j + 1, n):
                        z_r, z_i = z[i, j, 0], z[i, j, 1]
                        for s in range(j):  # Z_ij -= L_is conj(L_js)
                            ar, ai, br, bi = z[i, s, 0], z[i, s, 1], z[j, s, 0], z[j, s, 1]
                            for b in range(m):
                                z_r[b] -= ar[b] * br[b] + ai[b] * bi[b]
                                z_i[b] -= ai[b] * br[b] - ar[b] * bi[b]
                        for b in range(m):
                            z_r[b] *= inv[b]
                            z_i[b] *= inv[b]
                for k in range(n_ue):
                    for i in range(n):  # L u = p ghat
                        v_r, v_i, g_r, g_i = v[i, k, 0], v[i, k, 1], g[i, k, 0], g[i, k, 1]
                        for b in range(m):
                            v_r[b] = ul_power * g_r[b]
                            v_i[b] = ul_power * g_i[b]
                        for s in range(i):
                            lr, li, ur, ui = z[i, s, 0], z[i, s, 1], v[s, k, 0], v[s, k, 1]
                            for b in range(m):
                                v_r[b] -= lr[b] * ur[b] - li[b] * ui[b]
                                v_i[b] -= lr[b] * ui[b] + li[b] * ur[b]
                        inv = inv_d[i]
                        for b in range(m):
                            v_r[b] *= inv[b]
                            v_i[b] *= inv[b]
                    for i in range(n - 1, -1, -1):  # L^H v = u
                        v_r, v_i = v[i, k, 0], v[i, k, 1]
                        for s in range(i + 1, n):  # u_i -= conj(L_si) x_s
                            lr, li, ur, ui = z[s, i, 0], z[s, i, 1], v[s, k, 0], v[s, k, 1]
                            for b in range(m):
                                v_r[b] -= lr[b] * ur[b] + li[b] * ui[b]
                                v_i[b] -= lr[b] * ui[b] - li[b] * ur[b]
                        inv = inv_d[i]
                        for b in range(m):
                            v_r[b] *= inv[b]
                            v_i[b] *= inv[b]
            else:  # maximum ratio: v = ghat
                v[:, :, :, :m] = g[:, :, :, :m]
            for l in range(n_ue):
                for k in range(l, n_ue):  # x_lk = v_l^H ghat_k per lane
                    for i in range(0, n_pad, 3):
                        a0r, a0i, b0r, b0i = v[i, l, 0], v[i, l, 1], g[i, k, 0], g[i, k, 1]
                        a1r, a1i, b1r, b1i = v[i + 1, l, 0], v[i + 1, l, 1], g[i + 1, k, 0], g[i + 1, k, 1]
                        a2r, a2i, b2r, b2i = v[i + 2, l, 0], v[i + 2, l, 1], g[i + 2, k, 0], g[i + 2, k, 1]
                        if i == 0:
                            for b in range(m):
                                x[0, b] = a0r[b] * b0r[b] + a0i[b] * b0i[b] + a1r[b] * b1r[b] + a1i[b] * b1i[b] \
                                    + a2r[b] * b2r[b] + a2i[b] * b2i[b]
                                x[1, b] = a0r[b] * b0i[b] - a0i[b] * b0r[b] + a1r[b] * b1i[b] - a1i[b] * b1r[b] \
                                    + a2r[b] * b2i[b] - a2i[b] * b2r[b]
                        else:
                            for b in range(m):
                                x[0, b] += a0r[b] * b0r[b] + a0i[b] * b0i[b] + a1r[b] * b1r[b] + a1i[b] * b1i[b] \
                                    + a2r[b] * b2r[b] + a2i[b] * b2i[b]
                                x[1, b] += a0r[b] * b0i[b] - a0i[b] * b0r[b] + a1r[b] * b1i[b] - a1i[b] * b1r[b] \
                                    + a2r[b] * b2i[b] - a2i[b] * b2r[b]
                    sr = 0.0
                    si = 0.0
                    sp = 0.0
                    for b in range(m):
                        sr += x[0, b]
                        si += x[1, b]
                        sp += x[0, b] * x[0, b] + x[1, b] * x[1, b]
                    mean[a, l, k] += complex(sr, si)
                    power[a, l, k] += sp
                for i in range(n):
                    for j in range(i + 1):  # v_i conj(v_j)
                        ar, ai, br, bi = v[i, l, 0], v[i, l, 1], v[j, l, 0], v[j, l, 1]
                        sr = 0.0
                        si = 0.0
                        for b in range(m):
                            sr += ar[b] * br[b] + ai[b] * bi[b]
                            si += ai[b] * br[b] - ar[b] * bi[b]
                        outer[a, l, i, j] += complex(sr, si)


@numba.njit(cache=True, error_model="numpy")
def finish_moments(mean: np.ndarray, power: np.ndarray, outer: np.ndarray, error_cov: np.ndarray,
                   realizations: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """E||v_l||^2 (A,K), gain and gain_var (A,K,K) of ``ChannelStats`` from the sums of ``accumulate_moments``.

    Completes the triangles by Hermitian symmetry and adds the integrated-out estimation error,
    E|v_l^H g_k|^2 = E|v_l^H ghat_k|^2 + tr(C_k E{v_l v_l^H}); an AP whose precoder for UE l
    underflows to zero (absurdly far) contributes nothing instead of NaN.
    """
    n_ap, n_ue, n, _ = outer.shape
    scale = 1.0 / realizations
    cov = np.empty((n, n), dtype=np.complex128)
    vnorm = np.zeros((n_ap, n_ue))
    gain = np.zeros((n_ap, n_ue, n_ue), dtype=np.complex128)
    gain_var = np.zeros((n_ap, n_ue, n_ue))
    for a in range(n_ap):
        for l in range(n_ue):
            for i in range(n):
                for j in range(i):
                    cov[i, j] = outer[a, l, i, j] * scale
                    cov[j, i] = np.conj(cov[i, j])
                cov[i, i] = outer[a, l, i, i] * scale
                vnorm[a, l] += cov[i, i].real
            if vnorm[a, l] <= 0.0:
                continue
            root = np.sqrt(vnorm[a, l])
            for k in range(n_ue):
                if k >= l:
                    m_lk, p_lk = mean[a, l, k] * scale, power[a, l, k] * scale
                else:
                    m_lk, p_lk = np.conj(mean[a, k, l]) * scale, power[a, k, l] * scale
                err = 0.0  # tr(C_k E{v_l v_l^H})
                for i in range(n):
                    for j in range(n):
                        err += (error_cov[a, k, i, j] * cov[j, i]).real
                gain[a, l, k] = m_lk / root
                gain_var[a, l, k] = max(p_lk + err - (m_lk.real ** 2 + m_lk.imag ** 2), 0.0) / vnorm[a, l]
    return vnorm, gain, gain_var


@numba.njit(cache=True, error_model="numpy")
def estimation_terms(rtilde: np.ndarray, pilot: np.ndarray, n_pilots: int, ul_power: float,
                     noise_power: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``mix`` of ``accumulate_moments``, the error covariances C_k (A,K,N,N) and z_const (A,N,N).

    With tau_p Psi_t = V diag(lam) V^H, Psi_t = sum_{k: w_k = t} tau_p p Rtilde_k + sigma^2 I
    (Eq. mmse_estimator), Q = (tau_p Psi_t)^{-1/2} = V diag(lam^{-1/2}) V^H and B_k = Rtilde_k Q (t = w_k):
    mix_k = sqrt(1/2) sqrt(p) Rtilde_k Psi_t^{-1} (tau_p Psi_t)^{1/2} = sqrt(p/2) tau_p B_k and
    C_k = Rtilde_k - tau_p p Rtilde_k Psi_t^{-1} Rtilde_k = Rtilde_k - tau_p^2 p B_k B_k^H (Hermitian by
    construction); z_const = p sum_k C_k + sigma^2 I. Psi_t >= sigma^2 I, so lam > 0 even where
    R_NLoS is near-singular.
    """
    n_ap, n_ue, n, _ = rtilde.shape
    psi = np.empty((n, n), dtype=np.complex128)
    q = np.empty((n_pilots, n, n), dtype=np.complex128)
    bk = np.empty((n, n), dtype=np.complex128)
    mix = np.empty((n_ap, n_ue, n, n), dtype=np.complex128)
    error_cov = np.empty((n_ap, n_ue, n, n), dtype=np.complex128)
    z_const = np.zeros((n_ap, n, n), dtype=np.complex128)
    c_mix = n_pilots * np.sqrt(0.5 * ul_power)
    c_err = n_pilots * n_pilots * ul_power
    for a in range(n_ap):
        for t in range(n_pilots):
            psi[:] = 0.0
            for k in range(n_ue):
                if pilot[a, k] == t:
                    for i in range(n):
                        for j in range(n):
                            psi[i, j] += c_err * rtilde[a, k, i, j]
            for i in range(n):
                psi[i, i] += n_pilots * noise_power
            lam, vec = np.linalg.eigh(psi)
            inv_root = 1.0 / np.sqrt(lam)
            for i in range(n):
                for j in range(n):
                    s = 0j
                    for e in range(n):
                        s += vec[i, e] * inv_root[e] * np.conj(vec[j, e])
                    q[t, i, j] = s
        for k in range(n_ue):
            t = pilot[a, k]
            for i in range(n):
                for j in range(n):
                    s = 0j
                    for e in range(n):
                        s += rtilde[a, k, i, e] * q[t, e, j]
                    bk[i, j] = s
                    mix[a, k, i, j] = c_mix * s
            for i in range(n):
                for j in range(n):
                    s = 0j
                    for e in range(n):
                        s += bk[i, e] * np.conj(bk[j, e])
                    error_cov[a, k, i, j] = rtilde[a, k, i, j] - c_err * s
                    z_const[a, i, j] += ul_power * error_cov[a, k, i, j]
        for i in range(n):
            z_const[a, i, i] += noise_power
    return mix, error_cov, z_const
