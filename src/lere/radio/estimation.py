"""Channel statistics, MMSE estimation with known LoS mean, and Monte Carlo channel draws (Section II-B).

Arrays carry a leading AP axis ``A`` (the M UAVs of one geometry, or the stacked UAVs of several
geometries: channels of different APs are independent, so every per-AP quantity is computed
independently). ``pilot`` is (A, K): the pilot of each UE as seen by that AP's geometry.
"""

from __future__ import annotations

import numpy as np

__all__ = ["los_mean", "estimator_matrices", "sample_channels", "sample_estimates", "draw_observations",
           "estimates_from_observations", "pilot_onehot"]


def los_mean(beta: np.ndarray, kappa: np.ndarray, steering: np.ndarray) -> np.ndarray:
    """gbar_mk = sqrt(kappa/(kappa+1) beta) a(phi_mk), Eq. (los); shape (A, K, N)."""
    return np.sqrt(kappa / (kappa + 1.0) * beta)[..., None] * steering


def pilot_onehot(pilot: np.ndarray, n_pilots: int) -> np.ndarray:
    """S[a, k, t] = 1 if UE k uses pilot t (A, K, tau_p)."""
    return (pilot[..., None] == np.arange(n_pilots)).astype(float)


def estimator_matrices(rtilde: np.ndarray, pilot: np.ndarray, n_pilots: int, ul_power: float,
                       noise_power: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Psi per pilot (A, tau_p, N, N), the estimator matrix sqrt(p_k) Rtilde_mk Psi_mk^{-1} and the error covariance C_mk.

    Psi_mk = sum_{l in P_k} tau_p p_l Rtilde_ml + sigma^2 I (Eq. mmse_estimator);
    C_mk = Rtilde_mk - p_k tau_p Rtilde_mk Psi_mk^{-1} Rtilde_mk; the last two (A, K, N, N).
    """
    n = rtilde.shape[-1]
    onehot = pilot_onehot(pilot, n_pilots)
    psi_pilot = n_pilots * ul_power * np.einsum("akt,aknm->atnm", onehot, rtilde) + noise_power * np.eye(n)
    psi = np.take_along_axis(psi_pilot, pilot[:, :, None, None], axis=1)
    psi_inv_r = np.linalg.solve(psi, rtilde)  # Psi^{-1} Rtilde; both Hermitian, so Rtilde Psi^{-1} = (.)^H
    estimator = np.sqrt(ul_power) * np.conj(np.swapaxes(psi_inv_r, -1, -2))
    error_cov = rtilde - n_pilots * np.sqrt(ul_power) * (estimator @ rtilde)
    error_cov = 0.5 * (error_cov + np.conj(np.swapaxes(error_cov, -1, -2)))
    return psi_pilot, estimator, error_cov


def sample_channels(rng: np.random.Generator, gbar: np.ndarray, rtilde_sqrt: np.ndarray,
                    estimator: np.ndarray, pilot: np.ndarray, n_pilots: int, ul_power: float,
                    noise_power: float, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` draws of the true channels g and their MMSE estimates ghat, each (A, count, N, K).

    g_mk = gbar_mk + Rtilde_mk^{1/2} w; the despread pilot observation of pilot t is
    y_t = sum_{l: w_l = t} tau_p sqrt(p_l) g_ml + n_t, n_t ~ CN(0, tau_p sigma^2 I), and
    ghat_mk = gbar_mk + sqrt(p_k) Rtilde_mk Psi_mk^{-1} (y_{w_k} - ybar_{w_k}) (Eq. mmse_estimator).
    """
    n_ap, n_ue, n = gbar.shape
    w = rng.standard_normal((2, n_ap, n_ue, n, count))
    gtilde = rtilde_sqrt @ (np.sqrt(0.5) * (w[0] + 1j * w[1]))  # (A, K, N, r)
    z = rng.standard_normal((2, n_ap, n_pilots, n, count))
    noise = np.sqrt(0.5 * n_pilots * noise_power) * (z[0] + 1j * z[1])
    onehot_t = np.swapaxes(pilot_onehot(pilot, n_pilots), 1, 2)  # (A, tau_p, K)
    y = (n_pilots * np.sqrt(ul_power)) * (onehot_t @ gtilde.reshape(n_ap, n_ue, n * count))
    y = y.reshape(n_ap, n_pilots, n, count) + noise  # y_t - ybar_t
    y_k = np.take_along_axis(y, pilot[:, :, None, None], axis=1)  # (A, K, N, r)
    ghat_tilde = estimator @ y_k
    g = np.transpose(gtilde + gbar[..., None], (0, 3, 2, 1))
    ghat = np.transpose(ghat_tilde + gbar[..., None], (0, 3, 2, 1))
    return g, ghat


def draw_observations(rng: np.random.Generator, psi_sqrt: np.ndarray, count: int) -> np.ndarray:
    """``count`` draws of the centred pilot observations y_t - ybar_t, (A, tau_p, N, count).

    Observations of different pilots involve disjoint UEs and independent noise, so they are
    independent CN(0, tau_p Psi_t); ``psi_sqrt`` = (tau_p Psi_t)^{1/2}, (A, tau_p, N, N).
    """
    n_ap, n_pilots, n, _ = psi_sqrt.shape
    z = rng.standard_normal((2, n_ap, n_pilots, n, count))
    return psi_sqrt @ (np.sqrt(0.5) * (z[0] + 1j * z[1]))


def estimates_from_observations(y: np.ndarray, gbar: np.ndarray, estimator: np.ndarray,
                                pilot: np.ndarray) -> np.ndarray:
    """ghat_mk = gbar_mk + sqrt(p_k) Rtilde_mk Psi_mk^{-1} (y_{w_k} - ybar_{w_k}), (A, r, N, K)."""
    y_k = np.take_along_axis(y, pilot[:, :, None, None], axis=1)  # (A, K, N, r)
    return np.transpose(estimator @ y_k + gbar[..., None], (0, 3, 2, 1))


def sample_estimates(rng: np.random.Generator, gbar: np.ndarray, psi_sqrt: np.ndarray, estimator: np.ndarray,
                     pilot: np.ndarray, count: int) -> np.ndarray:
    """``count`` draws of the MMSE estimates ghat (A, count, N, K) without drawing the true channels.

    Same law as the estimates of :func:`sample_channels`, with tau_p instead of K + tau_p draws.
    """
    return estimates_from_observations(draw_observations(rng, psi_sqrt, count), gbar, estimator, pilot)
