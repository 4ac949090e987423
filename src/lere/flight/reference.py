"""Plain numpy reference of the FM model (Section III), vectorised over the batch, one step at a time.

It is the readable form of the compiled kernel in :mod:`lere.flight.kernels`: tests and the benchmark
compare the two. Every function works on arrays with a leading batch axis B.
"""

from __future__ import annotations

import math

import numpy as np

from lere.config import FlightParams

__all__ = [
    "M_MIX", "wrap_angle", "controller", "rotor_rk4", "generalized_input", "body_derivative",
    "body_rk4", "fm_loop",
]

# Eq. (allocation): plus configuration, rows = motors 1..4, columns = roll, pitch, yaw corrections
# (docs/design.md); the signs match Eq. (rotor_mixing): tau_x ~ T2 - T1, tau_y ~ T4 - T3,
# tau_z ~ W3 + W4 - W1 - W2.
M_MIX = np.array([[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0], [0.0, -1.0, 1.0], [0.0, 1.0, 1.0]])


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    return math.pi - np.mod(math.pi - a, 2.0 * math.pi)


def controller(x: np.ndarray, q_tgt: np.ndarray, psi_tgt: np.ndarray, p: FlightParams) -> np.ndarray:
    """Cascaded controller, Eqs. (pos_vel_error), (att_rate_ctrl), (allocation): motor commands u (B, 4).

    The twin of the kernel's ``lere.flight.kernels._controller``: a new control law changes both
    (docs/architecture.md "Adding a control law")."""
    e_q = q_tgt - x[:, 0:3]                                            # Eq. (pos_vel_error)
    v_cmd = np.asarray(p.k_pos) * e_q
    # Speed caps (docs/design.md, PX4-like): horizontal norm, then climb / descent separately.
    norm_xy = np.hypot(v_cmd[:, 0], v_cmd[:, 1])
    cap = p.max_speed_xy if p.speed_cap else math.inf
    scale = np.where(norm_xy > cap, cap / np.maximum(norm_xy, 1e-300), 1.0)
    v_cmd[:, 0:2] *= scale[:, None]
    v_cmd[:, 2] = np.clip(v_cmd[:, 2], -p.max_descent, p.max_climb)
    e_v = v_cmd - x[:, 3:6]
    # [phi_d, theta_d] = T_map R_psi K_vel,xy e_v,xy with R_psi = [[c, s], [-s, c]], T_map = [[0, -1], [1, 0]].
    kx, ky = p.k_vel_xy
    ex, ey = kx * e_v[:, 0], ky * e_v[:, 1]
    c, s = np.cos(x[:, 8]), np.sin(x[:, 8])
    e_xb = c * ex + s * ey
    e_yb = -s * ex + c * ey
    tilt = math.radians(p.max_tilt_deg)
    if p.tilt_limit == "norm":
        # PX4-like: the tilt pair keeps its direction and is shortened to the cap.
        norm = np.hypot(e_yb, e_xb)
        shrink = np.where(norm > tilt, tilt / np.maximum(norm, 1e-300), 1.0)
        phi_d, theta_d = -e_yb * shrink, e_xb * shrink
    else:
        phi_d = np.clip(-e_yb, -tilt, tilt)
        theta_d = np.clip(e_xb, -tilt, tilt)
    u_th = p.hover_throttle + p.k_vel_z * e_v[:, 2]
    e_att = np.stack([phi_d - x[:, 6], theta_d - x[:, 7], wrap_angle(psi_tgt - x[:, 8])], axis=1)
    omega_d = np.asarray(p.k_le) * e_att                               # Eq. (att_rate_ctrl)
    if p.rate_limit:
        rate_max = np.radians(p.max_body_rate_deg)
        omega_d = np.clip(omega_d, -rate_max, rate_max)
    c_w = np.asarray(p.k_lar) * (omega_d - x[:, 9:12])
    return np.clip(u_th[:, None] + c_w @ M_MIX.T, 0.0, 1.0)           # Eq. (allocation)


def rotor_rk4(w: np.ndarray, u: np.ndarray, p: FlightParams, h: float) -> np.ndarray:
    """Eqs. (motor_ode), (rk4speed): one RK4 step of the first-order rotor dynamics with u held."""
    def f(wi: np.ndarray) -> np.ndarray:
        return (p.throttle_gain * u + p.speed_bias - wi) / p.motor_time_constant
    k1 = f(w)
    k2 = f(w + 0.5 * h * k1)
    k3 = f(w + 0.5 * h * k2)
    k4 = f(w + h * k3)
    return w + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def generalized_input(w: np.ndarray, p: FlightParams) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (rotor_mixing): n = [f_s, tau_x, tau_y, tau_z] (B, 4) and varpi_res (B,) from rotor speeds."""
    thrust = p.thrust_coeff * w * w
    torque = p.torque_coeff * w * w
    n = np.stack([
        thrust.sum(axis=1),
        p.arm_length * (thrust[:, 1] - thrust[:, 0]),
        p.arm_length * (thrust[:, 3] - thrust[:, 2]),
        torque[:, 3] + torque[:, 2] - torque[:, 1] - torque[:, 0],
    ], axis=1)
    w_res = w[:, 3] + w[:, 2] - w[:, 1] - w[:, 0]
    return n, w_res


def body_derivative(x: np.ndarray, n: np.ndarray, w_res: np.ndarray, d_v: np.ndarray, d_w: np.ndarray,
                    p: FlightParams) -> np.ndarray:
    """F(x, n) of Eqs. (kinematics), (trans_dyn), (rot_dyn), batched: (B, 12)."""
    phi, th, psi = x[:, 6], x[:, 7], x[:, 8]
    om = x[:, 9:12]
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th), np.cos(psi), np.sin(psi)
    dx = np.empty_like(x)
    dx[:, 0:3] = x[:, 3:6]                                             # Eq. (kinematics)
    # R = Rz(psi) Ry(theta) Rx(phi); R e3 is its third column.
    r_e3 = np.stack([cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf], axis=1)
    dx[:, 3:6] = (n[:, 0] / p.mass)[:, None] * r_e3 + d_v              # Eq. (trans_dyn)
    dx[:, 5] -= p.gravity
    # T(Theta): body rates -> ZYX Euler-angle rates.
    wx, wy, wz = om[:, 0], om[:, 1], om[:, 2]
    dx[:, 6] = wx + (sf * wy + cf * wz) * st / ct
    dx[:, 7] = cf * wy - sf * wz
    dx[:, 8] = (sf * wy + cf * wz) / ct
    j = np.asarray(p.inertia)
    gyro = p.rotor_inertia * w_res[:, None] * np.stack([wy, -wx, np.zeros_like(wx)], axis=1)  # omega x e3
    dx[:, 9:12] = (n[:, 1:4] - np.cross(om, om * j) - gyro + d_w) / j   # Eq. (rot_dyn)
    return dx


def body_rk4(x: np.ndarray, n: np.ndarray, w_res: np.ndarray, d_v: np.ndarray, d_w: np.ndarray,
             p: FlightParams, h: float) -> np.ndarray:
    """Eq. (state_rk4): one RK4 step of the rigid body with the generalized input n held."""
    k1 = body_derivative(x, n, w_res, d_v, d_w, p)
    k2 = body_derivative(x + 0.5 * h * k1, n, w_res, d_v, d_w, p)
    k3 = body_derivative(x + 0.5 * h * k2, n, w_res, d_v, d_w, p)
    k4 = body_derivative(x + h * k3, n, w_res, d_v, d_w, p)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def fm_loop(x: np.ndarray, rotor: np.ndarray, q_tgt: np.ndarray, psi_tgt: np.ndarray, d_v: np.ndarray,
            d_w: np.ndarray, p: FlightParams, n_steps: int, h: float, traj: np.ndarray | None,
            status: np.ndarray, fail_step: np.ndarray) -> None:
    """Algorithm 1 for the whole batch, in place on ``x`` (B, 12) and ``rotor`` (B, 4).

    ``traj`` (n_steps+1, B, 9) receives [q, v, Theta] after every step when given. A UAV that
    produces a non-finite state (``status`` 1) or |pitch| >= pi/2 (``status`` 2) is frozen at its
    last good state and its step goes to ``fail_step``, as in the compiled kernel.
    """
    alive = status == 0
    # Overflow of a diverging UAV is detected and reported below; numpy's warnings would only repeat it.
    with np.errstate(over="ignore", invalid="ignore"):
        _fm_steps(x, rotor, q_tgt, psi_tgt, d_v, d_w, p, n_steps, h, traj, status, fail_step, alive)


def _fm_steps(x, rotor, q_tgt, psi_tgt, d_v, d_w, p, n_steps, h, traj, status, fail_step, alive) -> None:
    for r in range(n_steps):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        xa, wa = x[idx], rotor[idx]
        u = controller(xa, q_tgt[idx], psi_tgt[idx], p)
        w_new = rotor_rk4(wa, u, p, h)
        n, w_res = generalized_input(w_new, p)
        x_new = body_rk4(xa, n, w_res, d_v[idx], d_w[idx], p, h)
        finite = np.all(np.isfinite(x_new), axis=1) & np.all(np.isfinite(w_new), axis=1)
        upright = np.abs(x_new[:, 7]) < 0.5 * math.pi
        bad = ~(finite & upright)
        if np.any(bad):
            status[idx[bad]] = np.where(finite[bad], 2, 1)
            fail_step[idx[bad]] = r
            alive[idx[bad]] = False
        good = idx[~bad]
        x[good] = x_new[~bad]
        rotor[good] = w_new[~bad]
        if traj is not None:
            traj[r + 1] = x[:, 0:9]
