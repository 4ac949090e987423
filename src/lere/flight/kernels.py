"""Compiled FM kernel: Algorithm 1 for a batch of UAVs, all N_f steps in one call.

Array code only (docs/design.md "Conventions"): the parameters arrive packed in a float64 vector
(``pack_params``), outputs are caller-allocated, nothing is allocated inside the loops. The readable numpy form of every
line is :mod:`lere.flight.reference`; tests check that the two agree.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from lere.config import FlightParams

__all__ = ["pack_params", "fm_kernel", "N_PACKED"]

# fastmath without the no-NaN / no-inf assumptions (the divergence check needs them honoured):
# ~20 % faster, and the kernel still matches the numpy reference to ~1e-12 over a 1200-step slot.
_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
_JIT = {"cache": True, "fastmath": _FASTMATH, "nogil": True, "error_model": "numpy", "boundscheck": False}

# Packed layout (indices into the vector built by pack_params).
_MASS, _G, _L, _JX, _JY, _JZ, _JIN, _CT, _CM, _CW, _WB, _TM = range(12)
_KPX, _KPY, _KPZ, _KVX, _KVY, _KVZ = range(12, 18)
_KLE0, _KLE1, _KLE2, _KLAR0, _KLAR1, _KLAR2 = range(18, 24)
_VXY, _VUP, _VDN, _TILT, _UFF = range(24, 29)
_RATE0, _RATE1, _RATE2, _TILT_NORM = range(29, 33)
N_PACKED = 33


def pack_params(p: FlightParams) -> np.ndarray:
    """The FlightParams fields the kernel reads, as a float64 vector in the layout above."""
    return np.array([
        p.mass, p.gravity, p.arm_length, *p.inertia, p.rotor_inertia, p.thrust_coeff, p.torque_coeff,
        p.throttle_gain, p.speed_bias, p.motor_time_constant,
        *p.k_pos, *p.k_vel_xy, p.k_vel_z, *p.k_le, *p.k_lar,
        p.max_speed_xy if p.speed_cap else math.inf, p.max_climb, p.max_descent, math.radians(p.max_tilt_deg), p.hover_throttle,
        # Without rate_limit the limits are +inf, which the clip leaves exact (no branch in the loop).
        *(np.radians(p.max_body_rate_deg) if p.rate_limit else (math.inf,) * 3),
        1.0 if p.tilt_limit == "norm" else 0.0,
    ], dtype=np.float64)


@njit(**_JIT)
def _wrap(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    two_pi = 2.0 * math.pi
    return math.pi - ((math.pi - a) % two_pi)


@njit(inline="always", **_JIT)
def _controller(qx, qy, qz, vx, vy, vz, phi, th, psi, sps, cps, wx, wy, wz, tgx, tgy, tgz, tpsi, p):
    """Cascaded controller, Eqs. (pos_vel_error), (att_rate_ctrl), (allocation): the motor commands
    (u1, u2, u3, u4) of one UAV, given ``sps``, ``cps`` = sin, cos of its yaw ``psi``.

    The twin of :func:`lere.flight.reference.controller` (a new control law is this function and that one).
    """
    # --- Eq. (pos_vel_error) with the speed caps of docs/design.md ---
    cvx = p[_KPX] * (tgx - qx)
    cvy = p[_KPY] * (tgy - qy)
    cvz = p[_KPZ] * (tgz - qz)
    nxy = math.sqrt(cvx * cvx + cvy * cvy)
    if nxy > p[_VXY]:
        s = p[_VXY] / nxy
        cvx *= s
        cvy *= s
    cvz = min(max(cvz, -p[_VDN]), p[_VUP])
    ex = p[_KVX] * (cvx - vx)
    ey = p[_KVY] * (cvy - vy)
    ez = cvz - vz
    # [phi_d, theta_d] = T_map R_psi K_vel,xy e_v,xy
    tilt = p[_TILT]
    phi_d = sps * ex - cps * ey
    th_d = cps * ex + sps * ey
    if p[_TILT_NORM] > 0.5:
        nt = math.sqrt(phi_d * phi_d + th_d * th_d)
        if nt > tilt:
            s = tilt / nt
            phi_d *= s
            th_d *= s
    else:
        phi_d = min(max(phi_d, -tilt), tilt)
        th_d = min(max(th_d, -tilt), tilt)
    u_th = p[_UFF] + p[_KVZ] * ez
    # --- Eq. (att_rate_ctrl), the body-rate command clipped to the rate limits ---
    wdx = min(max(p[_KLE0] * (phi_d - phi), -p[_RATE0]), p[_RATE0])
    wdy = min(max(p[_KLE1] * (th_d - th), -p[_RATE1]), p[_RATE1])
    wdz = min(max(p[_KLE2] * _wrap(tpsi - psi), -p[_RATE2]), p[_RATE2])
    cx = p[_KLAR0] * (wdx - wx)
    cy = p[_KLAR1] * (wdy - wy)
    cz = p[_KLAR2] * (wdz - wz)
    # --- Eq. (allocation): u = clip(u_th 1 + M_mix c, 0, 1) ---
    u1 = min(max(u_th - cx - cz, 0.0), 1.0)
    u2 = min(max(u_th + cx - cz, 0.0), 1.0)
    u3 = min(max(u_th - cy + cz, 0.0), 1.0)
    u4 = min(max(u_th + cy + cz, 0.0), 1.0)
    return u1, u2, u3, u4


# inlined in numba's IR, so LLVM sees (and, under fastmath, optimises) the same code as four written-out copies:
# the results stay bit-identical to them
@njit(inline="always", **_JIT)
def _rotor_rk4(u: float, r: float, cw: float, wb: float, inv_tm: float, h: float, hh: float, h6: float) -> float:
    """Eqs. (motor_ode), (rk4speed): one RK4 step of a rotor speed ``r`` toward ``cw u + wb`` with ``u`` held."""
    s = cw * u + wb
    k1 = (s - r) * inv_tm
    k2 = (s - (r + hh * k1)) * inv_tm
    k3 = (s - (r + hh * k2)) * inv_tm
    k4 = (s - (r + h * k3)) * inv_tm
    return r + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


# Beyond this angle increment [rad] (an RK4 stage's or a step's) _shifted takes sin d and cos d from libm.
_SERIES_ANGLE = 0.05


@njit(inline="always", **_JIT)
def _shifted(s: float, c: float, d: float) -> tuple[float, float]:
    """(sin, cos) of x + d from s = sin x, c = cos x by angle addition.

    An RK4 stage or step moves an angle by a few milliradians, where the Taylor series of sin d and cos d
    to d^7 and d^8 are exact to rounding (next terms < 1e-17 relative at |d| = 0.05): a few
    multiplications instead of two libm calls, which were a third of the kernel's time.
    """
    if abs(d) < _SERIES_ANGLE:
        d2 = d * d
        sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
        cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)))
    else:
        sd = math.sin(d)
        cd = math.cos(d)
    return s * cd + c * sd, c * cd - s * sd


@njit(inline="always", **_JIT)
def _deriv(vx, vy, vz, sf, cf, st, ct, sp, cp, wx, wy, wz, f_s, tx, ty, tz, w_res, dvx, dvy, dvz, dwx, dwy, dwz, p):
    """Eqs. (kinematics)-(rot_dyn): the derivative of [v, Theta, omega] (dq/dt = v is the caller's),
    at the attitude given by the sines and cosines of roll (f), pitch (t) and yaw (p)."""
    a = f_s / p[_MASS]
    # dv = R(Theta) f_s e3 / m - g e3 + d_v, R = Rz Ry Rx (third column).
    ax = a * (cp * st * cf + sp * sf) + dvx
    ay = a * (sp * st * cf - cp * sf) + dvy
    az = a * (ct * cf) - p[_G] + dvz
    # dTheta = T(Theta) omega.
    q = sf * wy + cf * wz
    dphi = wx + q * st / ct
    dth = cf * wy - sf * wz
    dpsi = q / ct
    # domega = J^-1 (tau - omega x J omega - J_in w_res (omega x e3) + d_omega).
    jx, jy, jz = p[_JX], p[_JY], p[_JZ]
    g = p[_JIN] * w_res
    dwx_ = (tx - (wy * jz * wz - wz * jy * wy) - g * wy + dwx) / jx
    dwy_ = (ty - (wz * jx * wx - wx * jz * wz) + g * wx + dwy) / jy
    dwz_ = (tz - (wx * jy * wy - wy * jx * wx) + dwz) / jz
    return ax, ay, az, dphi, dth, dpsi, dwx_, dwy_, dwz_


@njit(**_JIT)
def fm_kernel(x, rotor, q_tgt, psi_tgt, d_v, d_w, p, n_steps, h, record, traj, status, fail_step):
    """Algorithm 1 over ``n_steps`` for every row of ``x`` (B, 12) / ``rotor`` (B, 4), in place.

    ``traj`` (n_steps+1, B, 9) receives [q, v, Theta] after each step when ``record``. A row whose
    state turns non-finite (``status`` 1) or whose |pitch| reaches pi/2 (``status`` 2) keeps its last
    good state and stops; ``fail_step`` gets the step.
    """
    nb = x.shape[0]
    hh = 0.5 * h
    h6 = h / 6.0
    half_pi = 0.5 * math.pi
    inv_tm = 1.0 / p[_TM]
    cw, wb, ct_, cm, arm = p[_CW], p[_WB], p[_CT], p[_CM], p[_L]
    for b in range(nb):
        qx, qy, qz = x[b, 0], x[b, 1], x[b, 2]
        vx, vy, vz = x[b, 3], x[b, 4], x[b, 5]
        phi, th, psi = x[b, 6], x[b, 7], x[b, 8]
        wx, wy, wz = x[b, 9], x[b, 10], x[b, 11]
        r1, r2, r3, r4 = rotor[b, 0], rotor[b, 1], rotor[b, 2], rotor[b, 3]
        tgx, tgy, tgz, tpsi = q_tgt[b, 0], q_tgt[b, 1], q_tgt[b, 2], psi_tgt[b]
        dvx, dvy, dvz = d_v[b, 0], d_v[b, 1], d_v[b, 2]
        dwx, dwy, dwz = d_w[b, 0], d_w[b, 1], d_w[b, 2]
        # sin and cos of roll, pitch and yaw: from libm once per call, then carried from step to step by
        # _shifted (the rounding drift over a 1200-step slot is ~1e-15, far below the 1e-12 agreement
        # with the reference)
        sf0, cf0 = math.sin(phi), math.cos(phi)
        st0, ct0 = math.sin(th), math.cos(th)
        sps, cps = math.sin(psi), math.cos(psi)
        for r in range(n_steps):
            u1, u2, u3, u4 = _controller(qx, qy, qz, vx, vy, vz, phi, th, psi, sps, cps, wx, wy, wz,
                                         tgx, tgy, tgz, tpsi, p)
            # --- Eqs. (motor_ode), (rk4speed): RK4 with u held ---
            n1 = _rotor_rk4(u1, r1, cw, wb, inv_tm, h, hh, h6)
            n2 = _rotor_rk4(u2, r2, cw, wb, inv_tm, h, hh, h6)
            n3 = _rotor_rk4(u3, r3, cw, wb, inv_tm, h, hh, h6)
            n4 = _rotor_rk4(u4, r4, cw, wb, inv_tm, h, hh, h6)
            # --- Eq. (rotor_mixing) ---
            t1, t2, t3, t4 = ct_ * n1 * n1, ct_ * n2 * n2, ct_ * n3 * n3, ct_ * n4 * n4
            f_s = t1 + t2 + t3 + t4
            tx = arm * (t2 - t1)
            ty = arm * (t4 - t3)
            tz = cm * (n4 * n4 + n3 * n3 - n2 * n2 - n1 * n1)
            w_res = n4 + n3 - n2 - n1
            # --- Eq. (state_rk4): RK4 of the rigid body with n held ---
            a1, a2, a3, a4, a5, a6, a7, a8, a9 = _deriv(
                vx, vy, vz, sf0, cf0, st0, ct0, sps, cps, wx, wy, wz,
                f_s, tx, ty, tz, w_res, dvx, dvy, dvz, dwx, dwy, dwz, p)
            sf, cf = _shifted(sf0, cf0, hh * a4)
            st, ct = _shifted(st0, ct0, hh * a5)
            sp, cp = _shifted(sps, cps, hh * a6)
            b1, b2, b3, b4, b5, b6, b7, b8, b9 = _deriv(
                vx + hh * a1, vy + hh * a2, vz + hh * a3, sf, cf, st, ct, sp, cp, wx + hh * a7, wy + hh * a8,
                wz + hh * a9, f_s, tx, ty, tz, w_res, dvx, dvy, dvz, dwx, dwy, dwz, p)
            sf, cf = _shifted(sf0, cf0, hh * b4)
            st, ct = _shifted(st0, ct0, hh * b5)
            sp, cp = _shifted(sps, cps, hh * b6)
            c1, c2, c3, c4, c5, c6, c7, c8, c9 = _deriv(
                vx + hh * b1, vy + hh * b2, vz + hh * b3, sf, cf, st, ct, sp, cp, wx + hh * b7, wy + hh * b8,
                wz + hh * b9, f_s, tx, ty, tz, w_res, dvx, dvy, dvz, dwx, dwy, dwz, p)
            sf, cf = _shifted(sf0, cf0, h * c4)
            st, ct = _shifted(st0, ct0, h * c5)
            sp, cp = _shifted(sps, cps, h * c6)
            d1, d2, d3, d4, d5, d6, d7, d8, d9 = _deriv(
                vx + h * c1, vy + h * c2, vz + h * c3, sf, cf, st, ct, sp, cp, wx + h * c7, wy + h * c8,
                wz + h * c9, f_s, tx, ty, tz, w_res, dvx, dvy, dvz, dwx, dwy, dwz, p)
            # dq/dt = v at the four stages: v, v + h/2 a, v + h/2 b, v + h c.
            nqx = qx + h6 * (6.0 * vx + h * (a1 + b1 + c1))
            nqy = qy + h6 * (6.0 * vy + h * (a2 + b2 + c2))
            nqz = qz + h6 * (6.0 * vz + h * (a3 + b3 + c3))
            nvx = vx + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            nvy = vy + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
            nvz = vz + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
            nphi = phi + h6 * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
            nth = th + h6 * (a5 + 2.0 * b5 + 2.0 * c5 + d5)
            npsi = psi + h6 * (a6 + 2.0 * b6 + 2.0 * c6 + d6)
            nwx = wx + h6 * (a7 + 2.0 * b7 + 2.0 * c7 + d7)
            nwy = wy + h6 * (a8 + 2.0 * b8 + 2.0 * c8 + d8)
            nwz = wz + h6 * (a9 + 2.0 * b9 + 2.0 * c9 + d9)
            # --- divergence: any NaN/inf poisons this sum (an ordered compare, which the fastmath
            # flags used cannot fold, unlike math.isfinite); pitch at +-90 deg makes T(Theta) singular ---
            chk = (nqx + nqy + nqz + nvx + nvy + nvz + nphi + nth + npsi + nwx + nwy + nwz
                   + n1 + n2 + n3 + n4)
            if not abs(chk) < 1e300:
                status[b] = 1
                fail_step[b] = r
                break
            if abs(nth) >= half_pi:
                status[b] = 2
                fail_step[b] = r
                break
            sf0, cf0 = _shifted(sf0, cf0, nphi - phi)
            st0, ct0 = _shifted(st0, ct0, nth - th)
            sps, cps = _shifted(sps, cps, npsi - psi)
            qx, qy, qz, vx, vy, vz = nqx, nqy, nqz, nvx, nvy, nvz
            phi, th, psi, wx, wy, wz = nphi, nth, npsi, nwx, nwy, nwz
            r1, r2, r3, r4 = n1, n2, n3, n4
            if record:
                traj[r + 1, b, 0] = qx
                traj[r + 1, b, 1] = qy
                traj[r + 1, b, 2] = qz
                traj[r + 1, b, 3] = vx
                traj[r + 1, b, 4] = vy
                traj[r + 1, b, 5] = vz
                traj[r + 1, b, 6] = phi
                traj[r + 1, b, 7] = th
                traj[r + 1, b, 8] = psi
        x[b, 0], x[b, 1], x[b, 2] = qx, qy, qz
        x[b, 3], x[b, 4], x[b, 5] = vx, vy, vz
        x[b, 6], x[b, 7], x[b, 8] = phi, th, psi
        x[b, 9], x[b, 10], x[b, 11] = wx, wy, wz
        rotor[b, 0], rotor[b, 1], rotor[b, 2], rotor[b, 3] = r1, r2, r3, r4
