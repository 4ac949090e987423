"""The quadrotor state carried between slots, the recorded trajectory, and the divergence error.

State layout (Section III-A): ``x = [q, v, Theta, omega]`` with ``q, v`` in the ENU inertial frame,
``Theta = (roll, pitch, yaw)`` ZYX Euler angles [rad] and ``omega`` the body angular rate [rad/s];
``rotor`` holds the four rotor speeds varpi_i [rad/s], which are part of the simulator state and
carry over from one slot to the next.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lere.config import FlightParams

__all__ = ["QuadState", "Trajectory", "FlightDivergenceError"]


class FlightDivergenceError(ValueError):
    """The flight simulation of some UAVs produced a non-finite state or a pitch beyond +-90 deg.

    ``indices`` lists the UAVs (batch rows) that diverged, ``steps`` the control step at which each
    one was detected and ``reasons`` why ("non-finite state" or "pitch beyond +-90 deg").
    """

    def __init__(self, indices: np.ndarray, steps: np.ndarray, reasons: list[str]) -> None:
        self.indices = np.asarray(indices, dtype=np.int64)
        self.steps = np.asarray(steps, dtype=np.int64)
        self.reasons = list(reasons)
        shown = ", ".join(f"UAV {i} at step {s} ({r})" for i, s, r in
                          zip(self.indices[:10], self.steps[:10], self.reasons[:10]))
        more = f" and {len(self.indices) - 10} more" if len(self.indices) > 10 else ""
        super().__init__(f"flight simulation diverged for {len(self.indices)} UAV(s): {shown}{more}")


def _as_batch(name: str, value: object, width: int) -> np.ndarray:
    """``value`` as a C-contiguous float64 (B, width) array with finite entries, else ValueError."""
    try:
        arr = np.array(value, dtype=np.float64, order="C")
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape (B, {width}): {exc}") from exc
    if arr.ndim != 2 or arr.shape[1] != width or arr.shape[0] < 1:
        raise ValueError(f"{name} must have shape (B, {width}) with B >= 1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        rows = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
        raise ValueError(f"{name} must be finite; non-finite entries in rows {rows[:10].tolist()}")
    return arr


@dataclass(frozen=True)
class QuadState:
    """A batch of B quadrotor states: ``x`` (B, 12) = [q, v, Theta, omega], ``rotor`` (B, 4) [rad/s].

    The arrays are copied, validated (finite, right shapes, |pitch| < 90 deg, rotor speeds >= 0)
    and made read-only on construction.
    """

    x: np.ndarray
    rotor: np.ndarray

    def __post_init__(self) -> None:
        x = _as_batch("state.x", self.x, 12)
        rotor = _as_batch("state.rotor", self.rotor, 4)
        if rotor.shape[0] != x.shape[0]:
            raise ValueError(f"state.rotor has {rotor.shape[0]} rows but state.x has {x.shape[0]}")
        if np.any(np.abs(x[:, 7]) >= 0.5 * math.pi):
            rows = np.flatnonzero(np.abs(x[:, 7]) >= 0.5 * math.pi)
            raise ValueError(f"state.x pitch must lie in (-pi/2, pi/2) (Euler ZYX singularity); rows "
                             f"{rows[:10].tolist()} are outside")
        if np.any(rotor < 0.0):
            raise ValueError("state.rotor speeds must be >= 0 rad/s")
        x.setflags(write=False)
        rotor.setflags(write=False)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "rotor", rotor)

    @classmethod
    def hover(cls, q: object, params: FlightParams, yaw: object = None) -> QuadState:
        """UAVs hovering at ``q`` (B, 3): zero velocity and rates, level, rotors at hover speed.

        ``yaw`` is a scalar or (B,) array [rad]; None means 0 (facing east).
        """
        if not isinstance(params, FlightParams):
            raise ValueError(f"params must be a FlightParams, got {type(params).__name__}")
        q = _as_batch("q", q, 3)
        b = q.shape[0]
        x = np.zeros((b, 12))
        x[:, 0:3] = q
        if yaw is not None:
            yaw_arr = np.asarray(yaw, dtype=np.float64)
            if yaw_arr.ndim > 1 or (yaw_arr.ndim == 1 and yaw_arr.shape[0] != b):
                raise ValueError(f"yaw must be a scalar or have shape ({b},), got shape {yaw_arr.shape}")
            if not np.all(np.isfinite(yaw_arr)):
                raise ValueError("yaw must be finite")
            x[:, 8] = yaw_arr
        rotor = np.full((b, 4), params.hover_rotor_speed)
        return cls(x, rotor)

    def __len__(self) -> int:
        return int(self.x.shape[0])

    @property
    def position(self) -> np.ndarray:
        """q (B, 3) [m], ENU."""
        return self.x[:, 0:3]

    @property
    def velocity(self) -> np.ndarray:
        """v (B, 3) [m/s], ENU."""
        return self.x[:, 3:6]

    @property
    def attitude(self) -> np.ndarray:
        """Theta (B, 3) = (roll, pitch, yaw) [rad], ZYX."""
        return self.x[:, 6:9]

    @property
    def omega(self) -> np.ndarray:
        """omega (B, 3) body angular rate [rad/s]."""
        return self.x[:, 9:12]


@dataclass(frozen=True)
class Trajectory:
    """One slot's recorded flight: ``t`` (n+1,) [s]; ``position``, ``velocity``, ``attitude`` (n+1, B, 3)
    at every control step (row 0 is the initial state); ``q_tgt`` (B, 3) the commanded targets."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    attitude: np.ndarray
    q_tgt: np.ndarray
