"""Radio engine (Section II) against independent truth: quadrature, closed forms, invariances."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate
from scipy.stats import ncx2

from lere.config import RadioParams
from lere.radio import (
    ChannelStats,
    assign_pilots,
    channel_statistics,
    channel_statistics_batch,
    downlink_se,
    downlink_terms,
    estimator_matrices,
    local_scattering,
    steering_vector,
)
from lere.radio.estimation import sample_channels, sample_estimates

ANCHOR_UAV = np.array([(250, 250, 100), (750, 250, 100), (250, 750, 100), (750, 750, 100)], float)


def anchor_ues() -> np.ndarray:
    return np.c_[np.random.default_rng(0).uniform(0, 1000, (10, 2)), np.full(10, 1.5)]


def ues(xy) -> np.ndarray:
    xy = np.asarray(xy, float)
    return np.c_[xy, np.full(len(xy), 1.5)]


# ----------------------------------------------------------------------------------------------
# local scattering
# ----------------------------------------------------------------------------------------------
def _quad_entry(lag: int, phi: float, spacing: float, asd: float) -> complex:
    pdf = lambda d: np.exp(-0.5 * (d / asd) ** 2) / (np.sqrt(2 * np.pi) * asd)  # noqa: E731
    arg = lambda d: 2 * np.pi * spacing * lag * np.sin(phi + d)  # noqa: E731
    kw = dict(limit=400, epsabs=1e-13, epsrel=1e-12)
    re = integrate.quad(lambda d: np.cos(arg(d)) * pdf(d), -20 * asd, 20 * asd, **kw)[0]
    im = integrate.quad(lambda d: np.sin(arg(d)) * pdf(d), -20 * asd, 20 * asd, **kw)[0]
    return re + 1j * im


@pytest.mark.parametrize("phi,asd_deg,n,spacing", [(0.3, 10.0, 6, 0.5), (-1.2, 5.0, 8, 0.5),
                                                   (2.5, 30.0, 5, 0.5), (0.9, 10.0, 4, 1.0)])
def test_local_scattering_matches_quadrature(phi, asd_deg, n, spacing):
    asd = np.radians(asd_deg)
    r = local_scattering(np.array([phi]), n, spacing, asd)[0]
    truth = np.array([[_quad_entry(l - m, phi, spacing, asd) for m in range(n)] for l in range(n)])
    np.testing.assert_allclose(r, truth, atol=1e-8, rtol=0)
    assert np.trace(r).real == pytest.approx(n, abs=1e-12)
    np.testing.assert_allclose(r, r.conj().T, atol=1e-14)
    assert np.linalg.eigvalsh(r).min() > -1e-10


def test_local_scattering_orientation_matches_steering_vector():
    phi = 0.7
    r = local_scattering(np.array([phi]), 8, 0.5, np.radians(0.5))[0]
    a = steering_vector(np.array(phi), 8, 0.5)
    mirror = steering_vector(np.array(-phi), 8, 0.5)
    np.testing.assert_allclose(r, np.outer(a, a.conj()), atol=0.05)
    assert np.linalg.norm(r - np.outer(mirror, mirror.conj())) > 1.0
    # zero ASD is exactly the LoS outer product
    np.testing.assert_allclose(local_scattering(np.array([phi]), 8, 0.5, 0.0)[0], np.outer(a, a.conj()), atol=1e-12)


def test_los_dominated_ue_covariance_points_at_its_azimuth():
    params = RadioParams(n_antennas=8, n_pilots=1)
    uav = np.array([[100.0, 100.0, 150.0]])
    ue = ues([[160.0, 180.0]])  # close and high elevation: LoS-dominated
    stats = channel_statistics(uav, ue, params, 10, np.random.default_rng(0))
    g = stats.los_mean[0, 0]
    cov = np.outer(g, g.conj()) + stats.nlos_cov[0, 0]
    top = np.linalg.eigh(cov)[1][:, -1]
    phi = stats.azimuth[0, 0]
    assert phi == pytest.approx(np.arctan2(80.0, 60.0))
    a, mirror = steering_vector(np.array(phi), 8, 0.5), steering_vector(np.array(-phi), 8, 0.5)
    assert abs(a.conj() @ top) ** 2 / 8 > 0.9
    assert abs(mirror.conj() @ top) ** 2 / 8 < 0.2


# ----------------------------------------------------------------------------------------------
# large scale, pilots
# ----------------------------------------------------------------------------------------------
def test_large_scale_quantities_follow_the_paper():
    params = RadioParams(n_pilots=1)
    uav = np.array([[0.0, 0.0, 101.5], [300.0, 400.0, 51.5]])
    ue = ues([[0.0, 0.0]])
    s = channel_statistics(uav, ue, params, 4, np.random.default_rng(0), area=None)
    np.testing.assert_allclose(s.distance[:, 0], [100.0, np.hypot(500.0, 50.0)])
    np.testing.assert_allclose(s.elevation[:, 0], [np.pi / 2, np.arctan2(50.0, 500.0)])
    alpha = np.degrees(s.elevation)
    p = 1 / (1 + 9.61 * np.exp(-0.16 * (alpha - 9.61)))
    np.testing.assert_allclose(s.p_los, p)
    np.testing.assert_allclose(s.kappa, np.minimum(10 ** (1.3 - 0.003 * s.distance), p / (1 - p)))
    beta_db = -20 * np.log10(4 * np.pi * 2e9 * s.distance / 3e8) - p * 1.0 - (1 - p) * 20.0
    np.testing.assert_allclose(s.beta, 10 ** (beta_db / 10))
    assert np.all(np.isfinite(s.kappa)) and np.all(np.isfinite(s.precoder_norm))


def test_pilot_assignment_least_contamination_at_master_ap():
    beta = np.array([[1.0, 0.1, 5.0, 0.2, 1.0],
                     [0.2, 3.0, 0.1, 4.0, 0.1]])
    pilot = assign_pilots(beta, 2)
    # UE0 -> 0, UE1 -> 1; UE2 master AP0: pilot loads (1.0, 0.1) -> 1; UE3 master AP1: loads
    # (0.2, 3.0 + 0.1) -> 0; UE4 master AP0 (tie goes to the first): loads (1.0 + 0.2, 0.1 + 5.0) -> 0
    np.testing.assert_array_equal(pilot, [0, 1, 1, 0, 0])
    np.testing.assert_array_equal(assign_pilots(beta, 5), np.arange(5))


# ----------------------------------------------------------------------------------------------
# MMSE estimation
# ----------------------------------------------------------------------------------------------
def _small_system(n=4, k=3, tau=2, m=2, seed=3):
    params = RadioParams(n_antennas=n, n_pilots=tau)
    rng = np.random.default_rng(seed)
    uav = np.c_[rng.uniform(0, 1000, (m, 2)), rng.uniform(50, 200, m)]
    ue = ues(rng.uniform(0, 1000, (k, 2)))
    return params, uav, ue


def test_mmse_error_covariance_and_orthogonality():
    params, uav, ue = _small_system()
    s = channel_statistics(uav, ue, params, 2, np.random.default_rng(0))
    pilot = np.broadcast_to(s.pilot, s.beta.shape).copy()
    psi, est, cov = estimator_matrices(s.nlos_cov, pilot, params.n_pilots, params.ul_power, params.noise_power)
    rng = np.random.default_rng(1)
    sqrt_r = np.linalg.cholesky(s.nlos_cov + 1e-30 * np.eye(params.n_antennas))
    g, ghat = sample_channels(rng, s.los_mean, sqrt_r, est, pilot, params.n_pilots, params.ul_power,
                              params.noise_power, 40000)
    e = g - ghat  # (A, r, N, K)
    dev = ghat - s.los_mean.transpose(0, 2, 1)[:, None]
    for a in range(s.beta.shape[0]):
        for k in range(s.beta.shape[1]):
            ek, dk = e[a, :, :, k], dev[a, :, :, k]
            scale = np.trace(s.nlos_cov[a, k]).real / params.n_antennas
            sample_c = ek.T @ ek.conj() / len(ek)
            np.testing.assert_allclose(sample_c, cov[a, k], atol=0.05 * scale)
            cross = ek.T @ dk.conj() / len(ek)
            assert np.abs(cross).max() < 0.03 * scale
            assert abs(ek.mean(axis=0)).max() < 0.03 * np.sqrt(scale)
    # the direct draw of the estimates used by the engine has the same law
    tau_psi_sqrt = np.linalg.cholesky(params.n_pilots * psi)
    ghat2 = sample_estimates(rng, s.los_mean, tau_psi_sqrt, est, pilot, 40000)
    dev2 = ghat2 - s.los_mean.transpose(0, 2, 1)[:, None]
    for a in range(s.beta.shape[0]):
        for k in range(s.beta.shape[1]):
            scale = np.trace(s.nlos_cov[a, k]).real / params.n_antennas
            c1 = dev[a, :, :, k].T @ dev[a, :, :, k].conj() / 40000
            c2 = dev2[a, :, :, k].T @ dev2[a, :, :, k].conj() / 40000
            np.testing.assert_allclose(c1, c2, atol=0.05 * scale)
            np.testing.assert_allclose(c2, s.nlos_cov[a, k] - cov[a, k], atol=0.05 * scale)


# ----------------------------------------------------------------------------------------------
# MR closed form (derived for known LoS mean and pilot contamination)
# ----------------------------------------------------------------------------------------------
def mr_closed_form(stats: ChannelStats, params: RadioParams, rho: np.ndarray):
    """Signal and I_k for MR, v_ml = ghat_ml, from the second-order statistics only.

    With a = gbar_ml, b = gbar_mk, Phi_ml = p tau Rtilde_ml Psi^{-1} Rtilde_ml, and, for k sharing
    l's pilot, D = E{gtilde_mk (ghat_ml - a)^H} = tau p Rtilde_mk Psi^{-1} Rtilde_ml (else 0):
      E{v^H g}   = a^H b + tr D
      E|v^H g|^2 = |a^H b + tr D|^2 + a^H Rtilde_mk a + b^H Phi_ml b + tr(Phi_ml Rtilde_mk)
      E||v||^2   = ||a||^2 + tr Phi_ml.
    """
    m_, k_ = stats.beta.shape
    tau, p = params.n_pilots, params.ul_power
    rt, gb = stats.nlos_cov, stats.los_mean
    amp = np.sqrt(rho * params.max_power)
    coh = np.zeros((k_, k_), complex)
    var = np.zeros((k_, k_))
    for m in range(m_):
        psi = {}
        for t in range(tau):
            psi[t] = sum(tau * p * rt[m, i] for i in range(k_) if stats.pilot[i] == t) + \
                params.noise_power * np.eye(rt.shape[-1])
        for l in range(k_):
            pinv = np.linalg.inv(psi[stats.pilot[l]])
            phi = p * tau * rt[m, l] @ pinv @ rt[m, l]
            ev = np.vdot(gb[m, l], gb[m, l]).real + np.trace(phi).real
            for k in range(k_):
                a, b = gb[m, l], gb[m, k]
                d = tau * p * rt[m, k] @ pinv @ rt[m, l] if stats.pilot[k] == stats.pilot[l] else 0 * phi
                mean = np.vdot(a, b) + np.trace(d)
                second = abs(mean) ** 2 + np.vdot(a, rt[m, k] @ a).real + np.vdot(b, phi @ b).real + \
                    np.trace(phi @ rt[m, k]).real
                coh[l, k] += amp[m, l] * mean / np.sqrt(ev)
                var[l, k] += amp[m, l] ** 2 * (second - abs(mean) ** 2) / ev
    signal = np.abs(np.diag(coh)) ** 2
    tot = np.abs(coh) ** 2 + var
    interference = tot.sum(axis=0) - np.diag(tot)
    return signal, interference, np.diag(var)


def test_mr_engine_matches_closed_form():
    params, uav, ue = _small_system(n=4, k=4, tau=2, m=3, seed=5)
    stats = channel_statistics(uav, ue, params, 30000, np.random.default_rng(2), precoder="mr")
    rho = np.random.default_rng(9).dirichlet(np.ones(4), size=3)
    d = downlink_terms(stats, rho)
    signal, interference, uncertainty = mr_closed_form(stats, params, rho)
    np.testing.assert_allclose(d.signal, signal, rtol=0.02)
    np.testing.assert_allclose(d.interference, interference, rtol=0.04)
    np.testing.assert_allclose(d.gain_uncertainty, uncertainty, rtol=0.04)
    np.testing.assert_allclose(d.total_interference, d.interference + d.gain_uncertainty)


def test_every_precoder_has_a_kernel_branch():
    from lere.radio.kernels import KERNEL_PRECODERS
    from lere.radio.precoding import PRECODERS

    assert set(PRECODERS) == set(KERNEL_PRECODERS)


def test_unknown_precoder_lists_valid_names():
    params, uav, ue = _small_system()
    with pytest.raises(ValueError, match=r"precoder.*\['lmmse', 'mr'\]"):
        channel_statistics(uav, ue, params, 4, np.random.default_rng(0), precoder="zf")


# ----------------------------------------------------------------------------------------------
# single UAV, single UE: noise-limited closed forms (N = 1: Rician scalar, quadrature over |ghat|^2)
# ----------------------------------------------------------------------------------------------
def _scalar_expectation(f, mean_sq: float, phi: float) -> float:
    """E f(|ghat|^2) for ghat ~ CN(gbar, phi): |ghat|^2 = phi/2 X, X ~ ncx2(2, 2|gbar|^2/phi)."""
    law = ncx2(2, 2 * mean_sq / phi)
    return integrate.quad(lambda x: f(0.5 * phi * x) * law.pdf(x), 0, np.inf, limit=400)[0]


@pytest.mark.parametrize("precoder", ["mr", "lmmse"])
def test_single_link_se_matches_noise_limited_closed_form(precoder):
    params = RadioParams(n_antennas=1, n_pilots=1)
    uav, ue = np.array([[400.0, 500.0, 120.0]]), ues([[900.0, 100.0]])
    stats = channel_statistics(uav, ue, params, 200000, np.random.default_rng(4), precoder=precoder)
    p, sigma2, tau = params.ul_power, params.noise_power, 1
    rt = stats.nlos_cov[0, 0, 0, 0].real
    gb2 = abs(stats.los_mean[0, 0, 0]) ** 2
    phi = p * tau * rt * rt / (tau * p * rt + sigma2)
    c = rt - phi
    if precoder == "mr":  # v = ghat
        ev, mean = gb2 + phi, gb2 + phi
        second = _scalar_expectation(lambda s: s * s, gb2, phi) + c * ev
    else:  # v = p ghat / (p |ghat|^2 + p c + sigma^2)
        b = p * c + sigma2
        mean = p * _scalar_expectation(lambda s: s / (p * s + b), gb2, phi)
        ev = p * p * _scalar_expectation(lambda s: s / (p * s + b) ** 2, gb2, phi)
        second = p * p * _scalar_expectation(lambda s: s * s / (p * s + b) ** 2, gb2, phi) + c * ev
    pdl = params.max_power
    sinr = pdl * mean ** 2 / ev / (pdl * (second - mean ** 2) / ev + sigma2)
    d = downlink_terms(stats, np.ones((1, 1)))
    assert d.sinr[0] == pytest.approx(sinr, rel=0.01)
    assert d.se[0] == pytest.approx(params.prelog * np.log2(1 + sinr), rel=0.01)
    assert d.interference[0] == 0.0


# ----------------------------------------------------------------------------------------------
# invariances and trends
# ----------------------------------------------------------------------------------------------
def test_permuting_uavs_and_ues_permutes_the_result():
    params = RadioParams(n_pilots=6)
    rng = np.random.default_rng(11)
    uav = np.c_[rng.uniform(0, 1000, (3, 2)), rng.uniform(50, 200, 3)]
    ue = ues(rng.uniform(0, 1000, (6, 2)))
    rho = rng.dirichlet(np.ones(6), size=3) * 0.9
    base = downlink_terms(channel_statistics(uav, ue, params, 20000, np.random.default_rng(1)), rho)
    pm, pk = np.array([2, 0, 1]), np.array([3, 5, 0, 1, 4, 2])
    perm = downlink_terms(channel_statistics(uav[pm], ue[pk], params, 20000, np.random.default_rng(2)),
                          rho[pm][:, pk])
    np.testing.assert_allclose(perm.se, base.se[pk], rtol=0.02, atol=0.01)
    np.testing.assert_allclose(perm.tx_power, base.tx_power[pm])
    # pilot contamination: permuting UAVs leaves the assignment (master APs) unchanged
    params2 = RadioParams(n_pilots=2)
    s1 = channel_statistics(uav, ue, params2, 20000, np.random.default_rng(1))
    s2 = channel_statistics(uav[pm], ue, params2, 20000, np.random.default_rng(2))
    np.testing.assert_array_equal(s1.pilot, s2.pilot)
    np.testing.assert_allclose(downlink_se(s2, rho[pm]), downlink_se(s1, rho), rtol=0.02, atol=0.01)


def test_doubling_power_in_noise_limited_case():
    params = RadioParams(n_pilots=1)
    uav = np.array([[100e3, 500.0, 100.0]])  # 100 km away: SINR << 1 and gain uncertainty << noise
    ue = ues([[500.0, 500.0]])
    stats = channel_statistics(uav, ue, params, 2000, np.random.default_rng(0))
    d1, d2 = downlink_terms(stats, np.array([[0.5]])), downlink_terms(stats, np.array([[1.0]]))
    assert d1.total_interference[0] < 1e-3 * params.noise_power
    assert d2.sinr[0] / d1.sinr[0] == pytest.approx(2.0, rel=2e-3)
    expected = params.prelog * np.log2((1 + 2 * d1.sinr[0]) / (1 + d1.sinr[0]))
    assert d2.se[0] - d1.se[0] == pytest.approx(expected, rel=2e-3)


def test_zero_power_ue_has_zero_se_and_budget_accounting():
    params = RadioParams()
    stats = channel_statistics(ANCHOR_UAV, anchor_ues(), params, 200, np.random.default_rng(0))
    rho = np.full((4, 10), 0.1)
    rho[:, 3] = 0.0
    d = downlink_terms(stats, rho)
    assert d.se[3] == 0.0 and d.signal[3] == 0.0
    assert np.all(d.se[np.arange(10) != 3] > 0)
    np.testing.assert_allclose(d.tx_power, 0.9 * params.max_power)
    assert np.all(d.total_interference >= d.interference) and np.all(d.coherent_interference <= d.interference)
    np.testing.assert_array_equal(downlink_se(stats, rho), d.se)
    assert np.all(downlink_se(stats, np.zeros((4, 10))) == 0.0)


def test_monte_carlo_convergence_and_design_anchor():
    params = RadioParams()
    rho = np.full((4, 10), 0.1)
    coarse = downlink_se(channel_statistics(ANCHOR_UAV, anchor_ues(), params, 1000, np.random.default_rng(1)), rho)
    fine = downlink_se(channel_statistics(ANCHOR_UAV, anchor_ues(), params, 20000, np.random.default_rng(2)), rho)
    assert abs(coarse.mean() - fine.mean()) < 0.03
    assert fine.mean() == pytest.approx(2.45, abs=0.03)  # docs/design.md sanity anchor


def test_degenerate_geometry_is_finite():
    params = RadioParams()
    uav = np.array([[500.0, 500.0, 100.0], [500.0, 500.0, 100.0], [1003.0, -2.0, 201.0]])  # coincident; outside Q
    ue = ues([[500.0, 500.0], [0.0, 1000.0], [250.0, 250.0]])  # UE 0 exactly below two UAVs
    d = downlink_terms(channel_statistics(uav, ue, params, 100, np.random.default_rng(0)), np.full((3, 3), 1 / 3))
    for f in dataclasses.fields(d):
        assert np.all(np.isfinite(getattr(d, f.name))), f.name
    assert np.all(d.se > 0)


def test_batch_matches_single_geometry():
    params = RadioParams()
    rng = np.random.default_rng(5)
    uav = np.concatenate([rng.uniform(0, 1000, (3, 4, 2)), rng.uniform(50, 200, (3, 4, 1))], axis=-1)
    ue = np.concatenate([rng.uniform(0, 1000, (3, 10, 2)), np.full((3, 10, 1), 1.5)], axis=-1)
    batch = channel_statistics_batch(uav, ue, params, 20000, np.random.default_rng(0))
    rho = np.full((4, 10), 0.1)
    for b in range(3):
        single = channel_statistics(uav[b], ue[b], params, 20000, np.random.default_rng(b + 1))
        np.testing.assert_array_equal(batch[b].beta, single.beta)
        np.testing.assert_array_equal(batch[b].pilot, single.pilot)
        np.testing.assert_allclose(downlink_se(batch[b], rho), downlink_se(single, rho), rtol=0.03, atol=0.02)


def test_large_configuration_runs():
    params = RadioParams(n_antennas=8)
    rng = np.random.default_rng(0)
    uav = np.c_[rng.uniform(0, 1000, (16, 2)), rng.uniform(50, 200, 16)]
    stats = channel_statistics(uav, ues(rng.uniform(0, 1000, (40, 2))), params, 50, rng)
    se = downlink_se(stats, np.full((16, 40), 1 / 40))
    assert se.shape == (40,) and np.all(np.isfinite(se)) and np.all(se >= 0)


# ----------------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------------
GOOD_UAV = np.array([[100.0, 100.0, 100.0], [900.0, 900.0, 150.0]])
GOOD_UE = ues([[200.0, 300.0], [700.0, 600.0], [500.0, 500.0]])


@settings(max_examples=30, deadline=None)
@given(m=st.integers(0, 3), k=st.sampled_from([0, 1, 2, 4, 5]), bad=st.sampled_from([np.nan, np.inf, -np.inf]),
       which=st.sampled_from(["uav", "ue"]))
def test_bad_positions_raise(m, k, bad, which):
    params = RadioParams(n_pilots=1)
    if which == "uav":
        uav = GOOD_UAV.copy()
        uav[m % 2, k % 3] = bad
        args, name = (uav, GOOD_UE), "uav_pos"
    else:
        ue = GOOD_UE.copy()
        ue[m % 3, k % 3] = bad
        args, name = (GOOD_UAV, ue), "ue_pos"
    with pytest.raises(ValueError, match=name):
        channel_statistics(*args, params, 4, np.random.default_rng(0))


@settings(max_examples=30, deadline=None)
@given(shape=st.sampled_from([(2,), (2, 4), (0, 3), (2, 3, 1), (3, 1)]))
def test_bad_shapes_raise(shape):
    params = RadioParams(n_pilots=1)
    with pytest.raises(ValueError, match="uav_pos"):
        channel_statistics(np.full(shape, 100.0), GOOD_UE, params, 4, np.random.default_rng(0))
    with pytest.raises(ValueError, match="ue_pos"):
        channel_statistics(GOOD_UAV, np.full(shape, 100.0), params, 4, np.random.default_rng(0))


@settings(max_examples=40, deadline=None)
@given(x=st.floats(-1e4, 1e4), y=st.floats(-1e4, 1e4))
def test_ue_outside_area_raises(x, y):
    ue = GOOD_UE.copy()
    ue[1, :2] = (x, y)
    inside = 0 <= x <= 1000 and 0 <= y <= 1000
    params = RadioParams(n_pilots=1)
    if inside:
        channel_statistics(GOOD_UAV, ue, params, 2, np.random.default_rng(0))
    else:
        with pytest.raises(ValueError, match="ue_pos"):
            channel_statistics(GOOD_UAV, ue, params, 2, np.random.default_rng(0))
        channel_statistics(GOOD_UAV, ue, params, 2, np.random.default_rng(0), area=None)


@settings(max_examples=20, deadline=None)
@given(z=st.floats(-100.0, 1.5))
def test_uav_at_or_below_ue_height_raises(z):
    uav = GOOD_UAV.copy()
    uav[1, 2] = z
    with pytest.raises(ValueError, match="uav_pos"):
        channel_statistics(uav, GOOD_UE, RadioParams(n_pilots=1), 2, np.random.default_rng(0))


@pytest.mark.parametrize("realizations", [0, -3, 2.5, True, "10"])
def test_bad_realizations_raise(realizations):
    with pytest.raises(ValueError, match="realizations"):
        channel_statistics(GOOD_UAV, GOOD_UE, RadioParams(n_pilots=1), realizations, np.random.default_rng(0))


def test_too_many_pilots_and_bad_rng_raise():
    with pytest.raises(ValueError, match="n_pilots"):
        channel_statistics(GOOD_UAV, GOOD_UE, RadioParams(n_pilots=4), 2, np.random.default_rng(0))
    with pytest.raises(ValueError, match="rng"):
        channel_statistics(GOOD_UAV, GOOD_UE, RadioParams(n_pilots=1), 2, 0)
    with pytest.raises(ValueError, match="area"):
        channel_statistics(GOOD_UAV, GOOD_UE, RadioParams(n_pilots=1), 2, np.random.default_rng(0), area=(1000.0, -1.0))
    # tau_p = K is allowed
    channel_statistics(GOOD_UAV, GOOD_UE, RadioParams(n_pilots=3), 2, np.random.default_rng(0))


_STATS = None


def _stats():
    global _STATS
    if _STATS is None:
        _STATS = channel_statistics(GOOD_UAV, GOOD_UE, RadioParams(n_pilots=1), 10, np.random.default_rng(0))
    return _STATS


@settings(max_examples=60, deadline=None)
@given(rho=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=6, max_size=6))
def test_rho_values(rho):
    arr = np.array(rho).reshape(2, 3)
    valid = np.all(np.isfinite(arr)) and arr.min() >= 0 and arr.sum(axis=1).max() <= 1 + 1e-9
    if valid:
        se = downlink_se(_stats(), arr)
        assert np.all(np.isfinite(se)) and np.all(se >= 0)
    else:
        with pytest.raises(ValueError, match="rho"):
            downlink_se(_stats(), arr)


@settings(max_examples=20, deadline=None)
@given(shape=st.sampled_from([(3, 2), (2,), (2, 3, 1), (6,), (2, 4)]))
def test_rho_shape(shape):
    with pytest.raises(ValueError, match="rho"):
        downlink_terms(_stats(), np.full(shape, 0.1))


def test_rho_budget_tolerance():
    rho = np.array([[0.5, 0.5 + 5e-10, 0.0], [1.0, 0.0, 0.0]])
    downlink_se(_stats(), rho)
    rho[0, 2] = 1e-8
    with pytest.raises(ValueError, match="rho row sums"):
        downlink_se(_stats(), rho)


@pytest.mark.parametrize("name", ["mr", "lmmse"])
def test_compiled_kernel_matches_numpy_reference(name):
    from lere.radio.estimation import estimates_from_observations
    from lere.radio.kernels import KERNEL_PRECODERS, accumulate_moments
    from lere.radio.precoding import PRECODERS

    params, uav, ue = _small_system(n=3, k=5, tau=2, m=2, seed=8)
    s = channel_statistics(uav, ue, params, 2, np.random.default_rng(0))
    pilot = np.broadcast_to(s.pilot, s.beta.shape).copy()
    tau, p = params.n_pilots, params.ul_power
    psi, est, cov = estimator_matrices(s.nlos_cov, pilot, tau, p, params.noise_power)
    psi_sqrt = np.linalg.cholesky(tau * psi)
    z_const = p * cov.sum(axis=1) + params.noise_power * np.eye(3)
    rng = np.random.default_rng(3)
    w_parts = rng.standard_normal((2, tau, 3, 2, 100))  # kernel layout: (A, tau, N, re/im, r)
    w = np.transpose(w_parts[:, :, :, 0] + 1j * w_parts[:, :, :, 1], (0, 3, 1, 2))  # (A, r, tau, N)
    # numpy reference
    y = np.sqrt(0.5) * np.einsum("atij,artj->atir", psi_sqrt, w)
    ghat = estimates_from_observations(y, s.los_mean, est, pilot)
    v = PRECODERS[name](ghat, z_const, p)
    x = np.conj(np.swapaxes(v, -1, -2)) @ ghat
    ref_mean, ref_power = x.sum(axis=1), (np.abs(x) ** 2).sum(axis=1)
    ref_outer = np.einsum("arnl,arml->alnm", v, v.conj())
    # kernel
    mix = np.ascontiguousarray(np.sqrt(0.5) * est @ np.take_along_axis(psi_sqrt, pilot[:, :, None, None], axis=1))
    mean, power = np.zeros((2, 5, 5), complex), np.zeros((2, 5, 5))
    outer = np.zeros((2, 5, 3, 3), complex)
    accumulate_moments(w_parts, np.ascontiguousarray(s.los_mean), mix, pilot,
                       np.ascontiguousarray(z_const), p, KERNEL_PRECODERS[name], mean, power, outer)
    scale = np.abs(ref_mean).max()
    np.testing.assert_allclose(np.triu(mean), np.triu(ref_mean), atol=1e-10 * scale)
    np.testing.assert_allclose(np.triu(power), np.triu(ref_power), atol=1e-10 * np.abs(ref_power).max())
    np.testing.assert_allclose(np.tril(outer), np.tril(ref_outer), atol=1e-10 * np.abs(ref_outer).max())
    np.testing.assert_allclose(ref_mean, np.conj(np.swapaxes(ref_mean, -1, -2)), atol=1e-10 * scale)  # Hermitian x


def test_lmmse_engine_matches_brute_force_monte_carlo():
    """Engine (error integrated out, cross-AP terms factored) vs plain sample means over physical draws."""
    from lere.radio.precoding import PRECODERS

    params, uav, ue = _small_system(n=4, k=5, tau=2, m=3, seed=12)
    stats = channel_statistics(uav, ue, params, 40000, np.random.default_rng(0))
    rho = np.random.default_rng(1).dirichlet(np.ones(5), size=3)
    tau, p, sigma2 = params.n_pilots, params.ul_power, params.noise_power
    pilot = np.broadcast_to(stats.pilot, stats.beta.shape).copy()
    _, est, cov = estimator_matrices(stats.nlos_cov, pilot, tau, p, sigma2)
    lam, vec = np.linalg.eigh(stats.nlos_cov)
    sqrt_r = (vec * np.sqrt(np.clip(lam, 0, None))[..., None, :]) @ np.conj(np.swapaxes(vec, -1, -2))
    g, ghat = sample_channels(np.random.default_rng(2), stats.los_mean, sqrt_r, est, pilot, tau, p, sigma2, 40000)
    v = PRECODERS["lmmse"](ghat, p * cov.sum(axis=1) + sigma2 * np.eye(4), p)
    eta = np.sqrt(rho * params.max_power / np.mean(np.sum(np.abs(v) ** 2, axis=2), axis=1))  # (M, K)
    x = np.einsum("ml,mrnl,mrnk->rlk", eta, v.conj(), g)  # sum_m f_ml^H g_mk per realization
    signal = np.abs(np.diagonal(x.mean(axis=0))) ** 2
    second = np.mean(np.abs(x) ** 2, axis=0)
    interference = second.sum(axis=0) - np.diag(second)
    sinr = signal / (second.sum(axis=0) - signal + sigma2)
    d = downlink_terms(stats, rho)
    np.testing.assert_allclose(d.signal, signal, rtol=0.03)
    np.testing.assert_allclose(d.interference, interference, rtol=0.04)
    np.testing.assert_allclose(d.se, params.prelog * np.log2(1 + sinr), rtol=0.02, atol=0.01)


def test_batch_with_one_generator_per_geometry_equals_lone_calls():
    # R = 10 000: the stacked 3 x 4 APs would chunk the draws (7281 realizations) where a lone call does
    # not (21 845), so this also checks that each geometry keeps its lone chunking.
    params = RadioParams()
    rng = np.random.default_rng(6)
    uav = np.concatenate([rng.uniform(0, 1000, (3, 4, 2)), rng.uniform(50, 200, (3, 4, 1))], axis=-1)
    ue = rng.uniform(0, 1000, (3, 10, 2))
    gens = [np.random.default_rng(b) for b in (11, 12, 13)]
    batch = channel_statistics_batch(uav, ue, params, 10_000, gens)
    for b in range(3):
        lone = np.random.default_rng(11 + b)
        single = channel_statistics(uav[b], ue[b], params, 10_000, lone)
        for name in ("beta", "pilot", "error_cov", "precoder_norm", "gain", "gain_var", "gain_lkm"):
            np.testing.assert_array_equal(getattr(batch[b], name), getattr(single, name), err_msg=name)
        assert gens[b].random() == lone.random()  # each stream is left where the lone call leaves it


def test_batch_generator_count_must_match():
    uav = np.full((2, 4, 3), 100.0)
    with pytest.raises(ValueError, match="sequence of 2"):
        channel_statistics_batch(uav, np.full((2, 10, 2), 10.0), RadioParams(), 10, [np.random.default_rng(0)])
