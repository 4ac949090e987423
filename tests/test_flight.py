"""The FM / IM flight model (Section III) against independent truth: closed forms, scipy's DOP853,
symmetries of the airframe, the numpy reference, and the stated input errors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from lere.config import FlightParams
from lere.flight import (FlightDivergenceError, QuadState, Trajectory, execute_fm, execute_fm_reference,
                         execute_im)
from lere.flight import reference as ref

P = FlightParams(disturbance=False)
P_DIST = FlightParams(disturbance=True)


def _random_states(rng: np.random.Generator, b: int) -> QuadState:
    """Non-trivial initial states: moving, tilted, rotating, with rotors away from hover."""
    x = np.zeros((b, 12))
    x[:, 0:3] = rng.uniform([0, 0, 60], [1000, 1000, 190], (b, 3))
    x[:, 3:6] = rng.uniform(-4, 4, (b, 3))
    x[:, 6:8] = rng.uniform(-0.3, 0.3, (b, 2))
    x[:, 8] = rng.uniform(-math.pi, math.pi, b)
    x[:, 9:12] = rng.uniform(-0.5, 0.5, (b, 3))
    rotor = P.hover_rotor_speed + rng.uniform(-40, 40, (b, 4))
    return QuadState(x, rotor)


def _targets(rng: np.random.Generator, state: QuadState) -> np.ndarray:
    return state.position + rng.uniform([-50, -50, -15], [50, 50, 15], (len(state), 3))


# ---------------------------------------------------------------------------------------------
# Equilibria and closed forms
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("run", [execute_fm, execute_fm_reference])
def test_hover_is_an_equilibrium(run):
    q0 = np.array([[100.0, 200.0, 100.0], [0.0, 0.0, 50.0]])
    state = QuadState.hover(q0, P, yaw=np.array([0.0, 1.2]))
    final, _ = run(state, q0, P)
    np.testing.assert_allclose(final.position, q0, atol=1e-9)
    np.testing.assert_allclose(final.velocity, 0.0, atol=1e-9)
    np.testing.assert_allclose(final.attitude, state.attitude, atol=1e-9)
    np.testing.assert_allclose(final.rotor, P.hover_rotor_speed, rtol=1e-12)


def test_hover_throttle_holds_the_weight():
    w = np.full((1, 4), P.throttle_gain * P.hover_throttle + P.speed_bias)   # rotor steady state at u_ff
    n, w_res = ref.generalized_input(w, P)
    assert n[0, 0] == pytest.approx(P.mass * P.gravity, rel=1e-12)
    np.testing.assert_allclose(n[0, 1:], 0.0, atol=1e-15)
    assert w_res[0] == 0.0


def test_rotor_rk4_matches_the_exponential_at_fourth_order():
    w0 = np.array([[300.0, 500.0, 700.0, 900.0]])
    u = np.array([[0.1, 0.4, 0.7, 1.0]])
    w_ss = P.throttle_gain * u + P.speed_bias
    t_end = 0.08
    exact = w_ss + (w0 - w_ss) * math.exp(-t_end / P.motor_time_constant)
    errors = []
    for h in (0.004, 0.002, 0.001):   # h / T_m small enough to be asymptotic
        w = w0.copy()
        for _ in range(round(t_end / h)):
            w = ref.rotor_rk4(w, u, P, h)
        errors.append(np.abs(w - exact).max())
    for coarse, fine in zip(errors, errors[1:]):
        assert 12.0 < coarse / fine < 20.0


def _piecewise_inputs(rng: np.random.Generator, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Generalized inputs from a fixed motor-command sequence (rotors at each command's steady state)."""
    u = np.clip(P.hover_throttle + rng.uniform(-0.04, 0.04, (segments, 4)), 0, 1)
    w = P.throttle_gain * u + P.speed_bias
    return ref.generalized_input(w, P)


def _x0() -> np.ndarray:
    return np.array([[1.0, -2.0, 100.0, 2.0, -1.0, 0.5, 0.2, -0.15, 0.7, 0.3, -0.2, 0.1]])


def test_body_rk4_converges_at_fourth_order_and_matches_dop853():
    rng = np.random.default_rng(3)
    seg_dt, segments = 0.02, 20
    n, w_res = _piecewise_inputs(rng, segments)
    d_v, d_w = np.array([[0.05, -0.02, 0.01]]), np.array([[1e-4, -2e-4, 5e-5]])

    def rhs(_t, y, k):
        return ref.body_derivative(y[None, :], n[k:k + 1], w_res[k:k + 1], d_v, d_w, P)[0]

    y = _x0()[0]
    for k in range(segments):
        y = solve_ivp(rhs, (0.0, seg_dt), y, method="DOP853", rtol=1e-13, atol=1e-13, args=(k,)).y[:, -1]
    truth = y

    errors = []
    for sub in (1, 2, 4, 8):
        h = seg_dt / sub
        x = _x0()
        for k in range(segments):
            for _ in range(sub):
                x = ref.body_rk4(x, n[k:k + 1], w_res[k:k + 1], d_v, d_w, P, h)
        errors.append(np.abs(x[0] - truth).max())
    ratios = [a / b for a, b in zip(errors, errors[1:])]
    assert all(12.0 < r < 20.0 for r in ratios), ratios
    assert errors[2] < 1e-8            # h = 0.005, the paper's step


def test_free_fall_with_motors_off():
    x = _x0().copy()
    x[:, 9:12] = 0.0
    n, w_res = ref.generalized_input(np.zeros((1, 4)), P)      # rotors stopped: no thrust, no torque
    zero = np.zeros((1, 3))
    h, steps = 0.005, 400
    for _ in range(steps):
        x = ref.body_rk4(x, n, w_res, zero, zero, P, h)
    t = h * steps
    x0 = _x0()[0]
    expected_q = x0[0:3] + x0[3:6] * t - np.array([0, 0, 0.5 * P.gravity * t * t])
    np.testing.assert_allclose(x[0, 0:3], expected_q, atol=1e-9)
    np.testing.assert_allclose(x[0, 3:6], x0[3:6] - np.array([0, 0, P.gravity * t]), atol=1e-10)
    np.testing.assert_allclose(x[0, 6:12], np.r_[x0[6:9], 0, 0, 0], atol=1e-12)


def test_pure_yaw_torque_spins_only_about_z():
    x = np.zeros((1, 12))
    x[0, 2] = 100.0
    tau_z = 0.01
    n = np.array([[P.mass * P.gravity, 0.0, 0.0, tau_z]])
    zero = np.zeros((1, 3))
    h, steps = 0.005, 200
    for _ in range(steps):
        x = ref.body_rk4(x, n, np.array([37.0]), zero, zero, P, h)   # gyroscopic term active too
    t = h * steps
    alpha = tau_z / P.inertia[2]
    assert x[0, 11] == pytest.approx(alpha * t, rel=1e-12)
    assert x[0, 8] == pytest.approx(0.5 * alpha * t * t, rel=1e-12)
    np.testing.assert_array_equal(x[0, [6, 7, 9, 10]], 0.0)
    np.testing.assert_allclose(x[0, 0:6], [0, 0, 100, 0, 0, 0], atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Symmetry, batching, compiled vs reference, determinism
# ---------------------------------------------------------------------------------------------
def test_half_turn_symmetric_targets_give_rotated_trajectories_exactly():
    # Turning the airframe by 180 deg about z swaps motors 1<->2 and 3<->4, which spin the same
    # way, so the model is exactly invariant: (dx, dy) and (-dx, -dy) fly rotated copies.
    q0 = np.array([[500.0, 500.0, 100.0], [500.0, 500.0, 100.0]])
    move = np.array([30.0, 12.0, -8.0])
    targets = q0 + np.array([move, move * [-1, -1, 1]])
    state = QuadState.hover(q0, P, yaw=np.array([0.3, 0.3 + math.pi]))
    _, traj = execute_fm(state, targets, P, record=True)
    rel = traj.position - q0
    np.testing.assert_allclose(rel[:, 1, 0:2], -rel[:, 0, 0:2], atol=1e-9)
    np.testing.assert_allclose(rel[:, 1, 2], rel[:, 0, 2], atol=1e-9)
    np.testing.assert_allclose(traj.attitude[:, 1, 0:2], traj.attitude[:, 0, 0:2], atol=1e-9)


@pytest.mark.parametrize("move", [[30.0, 20.0, 5.0], [30.0, 20.0, -10.0]])
def test_mirror_symmetric_targets_give_mirrored_trajectories(move):
    # A reflection y -> -y maps the airframe to its chiral twin (rotor spin senses swapped), so the
    # mirror is exact only up to the reaction-torque / gyroscopic coupling, and through the quadratic
    # thrust law a yaw correction changes roll vs pitch authority. Facing the target (no yaw turn)
    # the paths mirror to within 0.25 % of the move; with a 34 deg turn first, within 2 %.
    move = np.asarray(move)
    q0 = np.array([[500.0, 500.0, 100.0], [500.0, 500.0, 100.0]])
    targets = q0 + np.array([move, move * [1, -1, 1]])
    a = math.atan2(move[1], move[0])
    for yaw0, tol in ((np.array([a, -a]), 0.0025), (np.zeros(2), 0.02)):
        _, traj = execute_fm(QuadState.hover(q0, P, yaw=yaw0), targets, P, record=True)
        rel = traj.position - q0
        np.testing.assert_allclose(rel[:, 1] * [1, -1, 1], rel[:, 0], atol=tol * np.linalg.norm(move))
        np.testing.assert_allclose(traj.attitude[:, 1] * [-1, 1, -1], traj.attitude[:, 0], atol=20 * tol)
        assert np.abs(rel[-1, 0, 1]) > 10.0     # it flew: the check cannot pass for a UAV that stays put


def test_batched_equals_one_at_a_time():
    rng = np.random.default_rng(7)
    state = _random_states(rng, 6)
    targets = _targets(rng, state)
    batched, _ = execute_fm(state, targets, P)
    for i in range(6):
        single, _ = execute_fm(QuadState(state.x[i:i + 1], state.rotor[i:i + 1]), targets[i:i + 1], P)
        np.testing.assert_array_equal(single.x[0], batched.x[i])
        np.testing.assert_array_equal(single.rotor[0], batched.rotor[i])


def test_compiled_matches_numpy_reference():
    rng = np.random.default_rng(11)
    state = _random_states(rng, 8)
    targets = _targets(rng, state)
    fast, tf = execute_fm(state, targets, P_DIST, rng=np.random.default_rng(5), record=True)
    slow, ts = execute_fm_reference(state, targets, P_DIST, rng=np.random.default_rng(5), record=True)
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-8)
    np.testing.assert_allclose(fast.rotor, slow.rotor, rtol=1e-10)
    np.testing.assert_allclose(tf.position, ts.position, rtol=0, atol=1e-8)
    np.testing.assert_allclose(tf.attitude, ts.attitude, rtol=0, atol=1e-10)


@pytest.mark.parametrize("h", [1e-3, 0.02])
def test_compiled_matches_numpy_reference_for_a_tumbling_uav(h):
    # body rates of 30-60 rad/s turn the attitude by 0.015-1.2 rad per step and RK4 stage: the kernel's
    # carried sines and cosines (series for small increments, libm beyond) must still track the angles
    x = np.zeros((2, 12))
    x[:, 2] = 100.0
    x[0, 9:12] = [30.0, -20.0, 60.0]
    x[1, 6:12] = [0.4, -0.3, 2.5, -45.0, 35.0, -50.0]
    state = QuadState(x, np.full((2, 4), P.hover_rotor_speed))
    targets = np.array([[20.0, -10.0, 110.0], [-30.0, 25.0, 95.0]])
    fast, tf = execute_fm(state, targets, P, n_steps=40, h=h, record=True)
    slow, ts = execute_fm_reference(state, targets, P, n_steps=40, h=h, record=True)
    np.testing.assert_allclose(tf.attitude, ts.attitude, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tf.position, ts.position, rtol=0, atol=1e-9)


def test_deterministic_with_seeded_rng():
    rng = np.random.default_rng(2)
    state = _random_states(rng, 4)
    targets = _targets(rng, state)
    a, _ = execute_fm(state, targets, P_DIST, rng=np.random.default_rng(42))
    b, _ = execute_fm(state, targets, P_DIST, rng=np.random.default_rng(42))
    c, _ = execute_fm(state, targets, P_DIST, rng=np.random.default_rng(43))
    np.testing.assert_array_equal(a.x, b.x)
    assert np.abs(a.x - c.x).max() > 1e-6


def test_disturbance_off_ignores_rng():
    state = QuadState.hover([[0.0, 0.0, 100.0]], P)
    a, _ = execute_fm(state, [[10.0, 0.0, 100.0]], P)
    b, _ = execute_fm(state, [[10.0, 0.0, 100.0]], P, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(a.x, b.x)


# ---------------------------------------------------------------------------------------------
# Closed loop
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("step", [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0],
                                  [0.6, -0.6, 0.5]])
def test_closed_loop_settles_on_a_1m_step(step):
    q0 = np.array([[100.0, 100.0, 100.0]])
    target = q0 + np.asarray(step)
    final, _ = execute_fm(QuadState.hover(q0, P), target, P, n_steps=4000)      # 20 s
    assert np.linalg.norm(final.position - target) < 0.05
    assert np.linalg.norm(final.velocity) < 0.05


def test_50m_step_leaves_the_uav_near_but_still_moving():
    # docs/design.md: the loop is stable but under-damped; after one 6 s slot the UAV is close, not settled.
    q0 = np.array([[100.0, 100.0, 100.0]])
    final, _ = execute_fm(QuadState.hover(q0, P), q0 + [50.0, 0.0, 0.0], P)
    err = np.linalg.norm(final.position - (q0 + [50.0, 0.0, 0.0]))
    assert 0.1 < err < 5.0
    assert np.linalg.norm(final.velocity) > 1.0


def test_trajectory_record_is_consistent():
    rng = np.random.default_rng(4)
    state = _random_states(rng, 3)
    targets = _targets(rng, state)
    final, traj = execute_fm(state, targets, P, n_steps=50, h=0.01, record=True)
    assert isinstance(traj, Trajectory)
    assert traj.position.shape == traj.velocity.shape == traj.attitude.shape == (51, 3, 3)
    np.testing.assert_allclose(traj.t, 0.01 * np.arange(51))
    np.testing.assert_array_equal(traj.position[0], state.position)
    np.testing.assert_array_equal(traj.position[-1], final.position)
    np.testing.assert_array_equal(traj.attitude[-1], final.attitude)
    np.testing.assert_array_equal(traj.q_tgt, targets)
    assert execute_fm(state, targets, P, n_steps=5)[1] is None


def test_rotor_speeds_carry_over_between_slots():
    q0 = np.array([[0.0, 0.0, 100.0]])
    mid, _ = execute_fm(QuadState.hover(q0, P), q0 + [40.0, 0.0, 0.0], P, n_steps=200)
    assert np.abs(mid.rotor - P.hover_rotor_speed).max() > 1.0
    nxt, _ = execute_fm(mid, q0 + [40.0, 0.0, 0.0], P, n_steps=1)
    reset, _ = execute_fm(QuadState(mid.x, np.full((1, 4), P.hover_rotor_speed)), q0 + [40.0, 0.0, 0.0], P,
                          n_steps=1)
    assert np.abs(nxt.x - reset.x).max() > 0.0


def test_yaw_target_points_along_the_move_and_wraps():
    q0 = np.array([[0.0, 0.0, 100.0]])
    # From yaw +170 deg, a move towards -170 deg must turn 20 deg through +-180, not 340 the long way.
    state = QuadState.hover(q0, P, yaw=math.radians(170.0))
    tgt = q0 + [10 * math.cos(math.radians(-170)), 10 * math.sin(math.radians(-170)), 0.0]
    _, traj = execute_fm(state, tgt, P, record=True)
    yaw = traj.attitude[:, 0, 2]
    assert yaw.max() < math.radians(195.0) and yaw.min() > math.radians(165.0)
    assert math.cos(yaw[-1] - math.radians(-170.0)) > math.cos(math.radians(1.0))


# ---------------------------------------------------------------------------------------------
# IM model
# ---------------------------------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-1e3, 1e3)] * 3, *[st.floats(-60, 60)] * 3, st.floats(-3, 3)),
                min_size=1, max_size=5))
def test_im_hovers_at_the_target(rows):
    arr = np.array(rows)
    q0, move, yaw0 = arr[:, 0:3], arr[:, 3:6], arr[:, 6]
    state = QuadState.hover(q0, P, yaw=yaw0)
    out = execute_im(state, q0 + move, P)
    np.testing.assert_array_equal(out.position, q0 + move)
    np.testing.assert_array_equal(out.velocity, 0.0)
    np.testing.assert_array_equal(out.omega, 0.0)
    np.testing.assert_array_equal(out.attitude[:, 0:2], 0.0)
    np.testing.assert_allclose(out.rotor, P.hover_rotor_speed)
    dxy = (q0 + move)[:, 0:2] - q0[:, 0:2]
    moved = np.hypot(dxy[:, 0], dxy[:, 1]) > 1e-6
    np.testing.assert_allclose(out.attitude[moved, 2], np.arctan2(dxy[moved, 1], dxy[moved, 0]))
    np.testing.assert_array_equal(out.attitude[~moved, 2], yaw0[~moved])


# ---------------------------------------------------------------------------------------------
# Bad input and divergence
# ---------------------------------------------------------------------------------------------
def test_bad_state_raises_naming_it():
    good = QuadState.hover([[0.0, 0.0, 100.0]], P)
    with pytest.raises(ValueError, match="state.x"):
        QuadState(np.full((1, 12), np.nan), good.rotor)
    with pytest.raises(ValueError, match="state.x"):
        QuadState(np.zeros((1, 11)), good.rotor)
    with pytest.raises(ValueError, match="state.rotor"):
        QuadState(good.x, np.zeros((2, 4)))
    with pytest.raises(ValueError, match="state.rotor"):
        QuadState(good.x, -np.ones((1, 4)))
    bad_pitch = good.x.copy()
    bad_pitch[0, 7] = 1.6
    with pytest.raises(ValueError, match="pitch"):
        QuadState(bad_pitch, good.rotor)
    with pytest.raises(ValueError, match="state"):
        execute_fm(good.x, [[0.0, 0.0, 100.0]], P)
    with pytest.raises(ValueError, match="yaw"):
        QuadState.hover([[0.0, 0.0, 100.0]], P, yaw=[1.0, 2.0])


@pytest.mark.parametrize("run", [execute_fm, execute_fm_reference])
def test_bad_arguments_raise_naming_them(run):
    state = QuadState.hover([[0.0, 0.0, 100.0], [50.0, 0.0, 100.0]], P)
    ok = np.array([[10.0, 0.0, 100.0], [60.0, 0.0, 100.0]])
    cases = [
        (dict(q_tgt=ok[:1]), "q_tgt"),
        (dict(q_tgt=np.zeros((2, 2))), "q_tgt"),
        (dict(q_tgt=np.array([[np.nan, 0, 100], [0, 0, 100]])), "q_tgt"),
        (dict(q_tgt=np.array([[np.inf, 0, 100], [0, 0, 100]])), "q_tgt"),
        (dict(bounds=((0, 0, 50), (1000, 1000, 99))), "q_tgt"),
        (dict(bounds=((0, 0), (1000, 1000))), "bounds"),
        (dict(n_steps=0), "n_steps"),
        (dict(n_steps=2.5), "n_steps"),
        (dict(h=-0.01), "h"),
        (dict(h=float("nan")), "h"),
        (dict(params="flight"), "params"),
        (dict(params=P_DIST), "rng"),
        (dict(params=P_DIST, rng=np.random.RandomState(0)), "rng"),
        (dict(record="yes"), "record"),
    ]
    for kwargs, name in cases:
        args = dict(state=state, q_tgt=ok, params=P) | kwargs
        with pytest.raises(ValueError, match=name):
            run(**args)
    run(state, ok, P, n_steps=3, bounds=((0, 0, 50), (1000, 1000, 200)))     # inside Q: accepted
    with pytest.raises(ValueError, match="q_tgt"):
        execute_im(state, ok, P, bounds=((0, 0, 50), (1000, 1000, 99)))


@pytest.mark.parametrize("run", [execute_fm, execute_fm_reference])
def test_divergence_is_reported_with_the_uav_index(run):
    x = QuadState.hover(np.array([[0.0, 0.0, 100.0]] * 3), P).x.copy()
    x[1, 10] = 400.0                               # a pitch rate that flips the vehicle within a step or two
    state = QuadState(x, np.full((3, 4), P.hover_rotor_speed))
    with pytest.raises(FlightDivergenceError, match="UAV 1") as info:
        run(state, state.position, P)
    assert info.value.indices.tolist() == [1]
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("run", [execute_fm, execute_fm_reference])
def test_overflow_inside_the_loop_is_reported_as_non_finite(run):
    x = QuadState.hover(np.array([[0.0, 0.0, 100.0]] * 2), P).x.copy()
    x[0, 9:12] = 1e160                             # omega x J omega overflows to inf in the first stage
    state = QuadState(x, np.full((2, 4), P.hover_rotor_speed))
    with pytest.raises(FlightDivergenceError, match="non-finite") as info:
        run(state, state.position, P)
    assert info.value.indices.tolist() == [0]
    assert info.value.steps.tolist() == [0]


def test_euler_conventions_match_scipy_rotations():
    # R = Rz(psi) Ry(theta) Rx(phi) (intrinsic ZYX) and T(Theta) checked against scipy's rotations:
    # the thrust direction is R e3, and T(Theta) omega is the rate of the ZYX angles of R exp([omega] t).
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(9)
    for _ in range(20):
        phi, th, psi = rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)
        om = rng.uniform(-2, 2, 3)
        x = np.zeros((1, 12))
        x[0, 6:9] = phi, th, psi
        x[0, 9:12] = om
        f_s = 20.0
        dx = ref.body_derivative(x, np.array([[f_s, 0, 0, 0]]), np.zeros(1), np.zeros((1, 3)),
                                 np.zeros((1, 3)), P)[0]
        rot = Rotation.from_euler("ZYX", [psi, th, phi])
        np.testing.assert_allclose(dx[3:6] + [0, 0, P.gravity], rot.apply([0, 0, f_s / P.mass]), atol=1e-12)
        dt = 1e-6
        later = (rot * Rotation.from_rotvec(om * dt)).as_euler("ZYX")[::-1]
        earlier = (rot * Rotation.from_rotvec(-om * dt)).as_euler("ZYX")[::-1]
        np.testing.assert_allclose(dx[6:9], wrap_diff(later, earlier) / (2 * dt), rtol=1e-6, atol=1e-6)


def wrap_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a - b + math.pi) % (2 * math.pi) - math.pi


@settings(max_examples=25, deadline=None)
@given(st.floats(0, 1000), st.floats(0, 1000), st.floats(50, 200), st.floats(-math.pi, math.pi))
def test_hover_anywhere_any_yaw_stays_put(x, y, z, yaw):
    q0 = np.array([[x, y, z]])
    final, _ = execute_fm(QuadState.hover(q0, P, yaw=yaw), q0, P, n_steps=200)
    np.testing.assert_allclose(final.position, q0, atol=1e-9)
    np.testing.assert_allclose(final.attitude[0, 2], yaw, atol=1e-12)


def test_large_batches_run():
    rng = np.random.default_rng(0)
    q0 = np.column_stack([rng.uniform(0, 1000, (100_000, 2)), np.full(100_000, 100.0)])
    state = QuadState.hover(q0, P)
    final, _ = execute_fm(state, q0 + [1.0, 0.0, 0.0], P, n_steps=2)
    assert len(final) == 100_000 and np.all(np.isfinite(final.x))


def test_without_the_speed_cap_a_long_move_flies_faster_and_the_reference_agrees():
    rng = np.random.default_rng(2)
    capped = dataclasses.replace(P_DIST, disturbance=False)
    free = dataclasses.replace(capped, speed_cap=False)
    state = QuadState.hover(np.array([[0.0, 0.0, 100.0]]), capped)
    far = np.array([[800.0, 0.0, 100.0]])
    end_capped, tc = execute_fm(state, far, capped, record=True)
    end_free, tf = execute_fm(state, far, free, record=True)
    # K_pos e_q = 0.42 * 800 m = 336 m/s: the capped UAV stays near 12 m/s (its under-damped loop overshoots the
    # command a little), the uncapped one accelerates at its tilt limit far beyond it
    assert np.abs(tc.velocity[:, 0, 0]).max() < 15.0 < 25.0 < np.abs(tf.velocity[:, 0, 0]).max()
    assert end_free.position[0, 0] > end_capped.position[0, 0]
    slow, _ = execute_fm_reference(state, far, free, rng=rng)
    np.testing.assert_allclose(end_free.x, slow.x, rtol=0, atol=1e-8)
