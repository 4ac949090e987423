"""Closed-loop analysis of the FM model: poles, damping and bandwidth about hover, and step responses.

The linearisation differentiates the continuous-time closed loop (the controller of
:mod:`lere.flight.reference`, the rotor lag and the rigid body; state [x (12), rotor speeds (4)])
numerically about hover at yaw 0. There the loop splits exactly into independent channels: in rotor
coordinates common / roll / pitch / yaw-differential, the horizontal x channel is (q_x, v_x, theta,
omega_y, pitch rotors), the vertical one (q_z, v_z, common) and the heading one (psi, omega_z, yaw
rotors); :func:`closed_loop_modes` checks the split and reports each channel's poles. The
saturations (speed, tilt and rate caps, throttle clip) are inactive at hover, so the figures describe
small moves; large ones are cap-limited.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from lere.config import FlightParams, is_real
from lere.flight import reference as ref

__all__ = ["LoopModes", "closed_loop_modes", "StepResponse", "step_response"]

# Rotor speeds -> (common, roll, pitch, yaw) coordinates; orthonormal, rows follow M_MIX's signs.
_ROTOR_MODES = np.array([[1.0, 1.0, 1.0, 1.0], [-1.0, 1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 1.0],
                         [-1.0, -1.0, 1.0, 1.0]]) / np.array([[2.0], [math.sqrt(2.0)], [math.sqrt(2.0)], [2.0]])
# channel -> (state indices after the rotor change of coordinates, target index, output index)
_CHANNELS = {"horizontal": ([0, 3, 7, 10, 14], 0, 0), "vertical": ([2, 5, 12], 2, 2),
             "heading": ([8, 11, 15], 3, 8)}
_DOMINANT = 0.2       # poles slower than this fraction of the channel's fastest are its dominant ones
_ALTITUDE = 100.0


@dataclass(frozen=True)
class LoopModes:
    """One channel of the closed loop linearised about hover.

    ``poles`` [1/s] sorted by magnitude; ``dominant`` those slower than ``_DOMINANT`` times the fastest
    (the rate loop and rotor lag are an order of magnitude faster); ``damping`` the smallest damping
    ratio among the dominant poles (1 when all are real) and ``natural_frequency`` [rad/s] the
    magnitude of that pole; ``bandwidth`` [rad/s] where the gain from the target to the position (or
    yaw) first drops below 1/sqrt(2), ``peak_gain`` the largest gain of that transfer (> 1: resonance).
    """

    channel: str
    poles: tuple[complex, ...]
    dominant: tuple[complex, ...]
    damping: float
    natural_frequency: float
    bandwidth: float
    peak_gain: float

    def to_dict(self) -> dict[str, object]:
        """JSON-able form (poles as [re, im] pairs)."""
        pairs = [[float(z.real), float(z.imag)] for z in self.poles]
        dom = [[float(z.real), float(z.imag)] for z in self.dominant]
        return {"channel": self.channel, "poles": pairs, "dominant_poles": dom, "damping": self.damping,
                "natural_frequency_rad_s": self.natural_frequency, "bandwidth_rad_s": self.bandwidth,
                "peak_gain": self.peak_gain}


def _rhs(z: np.ndarray, target: np.ndarray, p: FlightParams) -> np.ndarray:
    """d/dt of [x, rotor] for the continuous closed loop with target [q_tgt, psi_tgt], no disturbance."""
    x, w = z[None, :12], z[None, 12:]
    u = ref.controller(x, target[None, :3], target[3:4], p)
    dw = (p.throttle_gain * u + p.speed_bias - w) / p.motor_time_constant
    n, w_res = ref.generalized_input(w, p)
    zero = np.zeros((1, 3))
    return np.concatenate([ref.body_derivative(x, n, w_res, zero, zero, p)[0], dw[0]])


def _jacobians(p: FlightParams) -> tuple[np.ndarray, np.ndarray]:
    """A = d rhs / d z (16, 16) and B = d rhs / d target (16, 4) at hover, by central differences."""
    z0 = np.concatenate([[0.0, 0.0, _ALTITUDE], np.zeros(9), np.full(4, p.hover_rotor_speed)])
    t0 = np.array([0.0, 0.0, _ALTITUDE, 0.0])

    def diff(f, at: np.ndarray) -> np.ndarray:
        cols = []
        for j in range(at.size):
            eps = 1e-6 * max(1.0, abs(at[j]))
            d = np.zeros(at.size)
            d[j] = eps
            cols.append((f(at + d) - f(at - d)) / (2.0 * eps))
        return np.column_stack(cols)

    return diff(lambda z: _rhs(z, t0, p), z0), diff(lambda t: _rhs(z0, t, p), t0)


def _bandwidth(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[float, float]:
    """-3 dB frequency and peak of |c (jw - a)^-1 b| on a log grid, the crossing refined by bisection."""
    eye = np.eye(a.shape[0])

    def gain(w: float) -> float:
        return float(abs(c @ np.linalg.solve(1j * w * eye - a, b)))

    grid = np.logspace(-3, 3, 601)
    gains = np.array([gain(w) for w in grid])
    below = np.flatnonzero(gains < 1.0 / math.sqrt(2.0))
    if below.size == 0 or below[0] == 0:
        raise ValueError(f"no -3 dB crossing of the closed loop in [{grid[0]}, {grid[-1]}] rad/s")
    lo, hi = grid[below[0] - 1], grid[below[0]]
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if gain(mid) >= 1.0 / math.sqrt(2.0) else (lo, mid)
    return math.sqrt(lo * hi), float(gains.max())


def closed_loop_modes(params: FlightParams) -> dict[str, LoopModes]:
    """Poles, damping and bandwidth of the horizontal, vertical and heading channels about hover."""
    if not isinstance(params, FlightParams):
        raise ValueError(f"params must be a FlightParams, got {type(params).__name__}")
    a, b = _jacobians(params)
    s = np.eye(16)
    s[12:, 12:] = _ROTOR_MODES
    a, b = s @ a @ s.T, s @ b
    out = {}
    for name, (idx, target, output) in _CHANNELS.items():
        rest = [i for i in range(16) if i not in idx]
        coupling = max(np.abs(a[np.ix_(idx, rest)]).max(), np.abs(a[np.ix_(rest, idx)]).max())
        if coupling > 1e-6 * np.abs(a).max():
            raise ValueError(f"the {name} channel does not decouple at hover (coupling {coupling:.3g})")
        block = a[np.ix_(idx, idx)]
        poles = np.linalg.eigvals(block)
        poles = poles[np.argsort(np.abs(poles), kind="stable")]
        dominant = poles[np.abs(poles) < _DOMINANT * np.abs(poles).max()]
        zeta = -dominant.real / np.abs(dominant)
        k = int(np.argmin(zeta))
        c = np.zeros(len(idx))
        c[idx.index(output)] = 1.0
        bw, peak = _bandwidth(block, b[idx, target], c)
        out[name] = LoopModes(channel=name, poles=tuple(complex(z) for z in poles),
                              dominant=tuple(complex(z) for z in dominant), damping=float(zeta[k]),
                              natural_frequency=float(abs(dominant[k])), bandwidth=bw, peak_gain=peak)
    return out


@dataclass(frozen=True)
class StepResponse:
    """A ``distance`` [m] step from hover along +x (facing it), flown for ``duration`` [s] without
    disturbance: ``overshoot`` [fraction of the step], ``settling_time`` [s] after which the error
    stays within ``band`` of the step (inf: never within the duration), ``peak_pitch_deg``."""

    distance: float
    duration: float
    band: float
    overshoot: float
    settling_time: float
    peak_pitch_deg: float

    def to_dict(self) -> dict[str, float | None]:
        """JSON-able form (a step that never settles has settling time None)."""
        return {"distance_m": self.distance, "duration_s": self.duration, "band": self.band,
                "overshoot": self.overshoot,
                "settling_time_s": self.settling_time if math.isfinite(self.settling_time) else None,
                "peak_pitch_deg": self.peak_pitch_deg}


def step_response(params: FlightParams, distance: float = 1.0, duration: float = 20.0,
                  band: float = 0.02) -> StepResponse:
    """Fly the horizontal step with the compiled kernel and measure it (see :class:`StepResponse`)."""
    from lere.flight import QuadState, execute_fm

    if not isinstance(params, FlightParams):
        raise ValueError(f"params must be a FlightParams, got {type(params).__name__}")
    for name, value in (("distance", distance), ("duration", duration), ("band", band)):
        if not is_real(value) or value <= 0:
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    p = dataclasses.replace(params, disturbance=False)
    q0 = np.array([[0.0, 0.0, _ALTITUDE]])
    n_steps = max(1, round(duration / p.step_size))
    _, traj = execute_fm(QuadState.hover(q0, p), q0 + [distance, 0.0, 0.0], p, n_steps=n_steps, record=True)
    err = np.linalg.norm(traj.position[:, 0] - (q0[0] + [distance, 0.0, 0.0]), axis=1)
    outside = np.flatnonzero(err > band * distance)
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] == err.size - 1:
        settle = math.inf
    else:
        settle = float(traj.t[outside[-1] + 1])
    overshoot = max(0.0, float(traj.position[:, 0, 0].max() - distance) / distance)
    return StepResponse(distance=float(distance), duration=float(traj.t[-1]), band=float(band),
                        overshoot=overshoot, settling_time=settle,
                        peak_pitch_deg=float(np.degrees(np.abs(traj.attitude[:, 0, 1]).max())))
