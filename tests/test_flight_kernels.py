"""The rotor stage of the compiled FM kernel against the RK4 step of the motor ODE in closed form."""

import numpy as np
import pytest

from lere.flight.kernels import _rotor_rk4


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
