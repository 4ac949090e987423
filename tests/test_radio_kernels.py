"""The compiled estimator set-up of lere.radio.kernels against the readable numpy estimator."""

from __future__ import annotations

import numpy as np

from lere.config import RadioParams
from lere.radio import channel_statistics, estimator_matrices
from lere.radio.kernels import estimation_terms


def test_compiled_estimation_terms_match_numpy_estimator():
    """mix = sqrt(1/2) estimator (tau_p Psi)^{1/2}, C and z_const as estimator_matrices gives them."""
    params = RadioParams(n_antennas=4, n_pilots=2)
    rng = np.random.default_rng(5)
    uav = np.c_[rng.uniform(0, 1000, (3, 2)), rng.uniform(50, 200, 3)]
    s = channel_statistics(uav, rng.uniform(0, 1000, (5, 2)), params, 2, np.random.default_rng(0))
    pilot = np.broadcast_to(s.pilot, s.beta.shape).copy()
    tau, p, sigma2 = params.n_pilots, params.ul_power, params.noise_power
    psi, est, cov = estimator_matrices(s.nlos_cov, pilot, tau, p, sigma2)
    lam, vec = np.linalg.eigh(tau * psi)
    root = (vec * np.sqrt(lam)[..., None, :]) @ np.conj(np.swapaxes(vec, -1, -2))
    mix, error_cov, z_const = estimation_terms(np.ascontiguousarray(s.nlos_cov), pilot, tau, p, sigma2)
    ref_mix = np.sqrt(0.5) * est @ np.take_along_axis(root, pilot[:, :, None, None], axis=1)
    np.testing.assert_allclose(mix, ref_mix, atol=1e-10 * np.abs(ref_mix).max())
    np.testing.assert_allclose(error_cov, cov, atol=1e-10 * np.abs(cov).max())
    np.testing.assert_allclose(z_const, p * cov.sum(axis=1) + sigma2 * np.eye(4), atol=1e-10 * np.abs(z_const).max())
    np.testing.assert_array_equal(error_cov, s.error_cov)
