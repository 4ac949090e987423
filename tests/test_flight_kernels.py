"""The stages of the compiled FM kernel against independent truths: the rotor step against the RK4 step of
the motor ODE in closed form, the controller against its numpy twin in :mod:`lere.flight.reference`."""

import math

import numpy as np
import pytest

from lere.config import FlightParams
from lere.flight import reference as ref
from lere.flight.kernels import _controller, _rotor_rk4, pack_params


@pytest.mark.parametrize("u, r, h", [(0.55, 400.0, 0.005), (0.0, 900.0, 0.01), (1.0, 100.0, 0.002)])
def test_rotor_rk4_is_the_rk4_step_of_the_linear_motor_ode(u, r, h):
    # dr/dt = (cw u + wb - r) / T_m is linear, so one RK4 step multiplies the distance to the target
    # speed by the degree-4 Taylor polynomial of exp(-h / T_m)
    cw, wb, t_m = 1148.0, -141.4, 0.0136
    target = cw * u + wb
    z = h / t_m
    expected = target + (r - target) * (1.0 - z + z**2 / 2.0 - z**3 / 6.0 + z**4 / 24.0)
    got = _rotor_rk4(u, r, cw, wb, 1.0 / t_m, h, 0.5 * h, h / 6.0)
    assert got == pytest.approx(expected, rel=1e-13, abs=1e-9)
    assert np.isfinite(got)


@pytest.mark.parametrize("params", [
    FlightParams(), FlightParams(profile="px4"), FlightParams(speed_cap=False),
    FlightParams(profile="px4", rate_limit=False), FlightParams(tilt_limit="norm"),
], ids=["paper", "px4", "paper-uncapped", "px4-no-rate-limit", "paper-norm-tilt"])
def test_controller_matches_the_reference_controller(params):
    # near and far targets (inside and beyond the speed and tilt caps), moving, tilted and spinning UAVs,
    # motor commands inside (0, 1) and clipped at either end
    rng = np.random.default_rng(7)
    b = 400
    x = np.zeros((b, 12))
    x[:, 0:3] = rng.uniform([0, 0, 60], [1000, 1000, 190], (b, 3))
    x[:, 3:6] = rng.normal(0.0, [6.0, 6.0, 2.0], (b, 3))
    x[:, 6:8] = rng.normal(0.0, 0.3, (b, 2))
    x[:, 8] = rng.uniform(-math.pi, math.pi, b)
    x[:, 9:12] = rng.normal(0.0, 0.5, (b, 3))
    q_tgt = x[:, 0:3] + rng.uniform(-1.0, 1.0, (b, 3)) * rng.choice([2.0, 30.0, 400.0], (b, 1))
    psi_tgt = rng.uniform(-math.pi, math.pi, b)
    expected = ref.controller(x, q_tgt, psi_tgt, params)
    packed = pack_params(params)
    got = np.array([_controller(*x[i, 0:9], math.sin(x[i, 8]), math.cos(x[i, 8]), *x[i, 9:12], *q_tgt[i],
                                psi_tgt[i], packed) for i in range(b)])
    assert ((expected > 0.0) & (expected < 1.0)).any() and (expected == 0.0).any() and (expected == 1.0).any()
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-13)
