"""FM and IM execution of one slot for a batch of UAVs (Section III, Algorithm 1).

``execute_fm`` validates, computes the slot's yaw targets and disturbances, calls the compiled
kernel once for all N_f steps and all UAVs, and checks the result. ``execute_fm_reference`` is the
same function over the plain numpy loop (for tests and the benchmark). ``execute_im`` is the ideal
model: the UAV is put hovering at its target.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lere.config import FlightParams, is_integer, is_real
from lere.flight import reference
from lere.flight.kernels import fm_kernel, pack_params
from lere.flight.state import FlightDivergenceError, QuadState, Trajectory, _as_batch

__all__ = ["execute_fm", "execute_fm_reference", "execute_im", "yaw_targets", "draw_disturbances", "MIN_YAW_MOVE"]

MIN_YAW_MOVE = 1e-6
"""Horizontal moves shorter than this [m] keep the current yaw (atan2 of ~0 is noise)."""

_REASONS = {1: "non-finite state", 2: "pitch beyond +-90 deg"}


def yaw_targets(q0: np.ndarray, q_tgt: np.ndarray, yaw0: np.ndarray) -> np.ndarray:
    """psi_tgt = atan2(y_tgt - y0, x_tgt - x0) per UAV (Section III-B); the current yaw if the move is ~0."""
    dx = q_tgt[:, 0] - q0[:, 0]
    dy = q_tgt[:, 1] - q0[:, 1]
    return np.where(np.hypot(dx, dy) > MIN_YAW_MOVE, np.arctan2(dy, dx), yaw0)


def _check_common(state: QuadState, q_tgt: object, params: FlightParams, bounds: object) -> np.ndarray:
    if not isinstance(state, QuadState):
        raise ValueError(f"state must be a QuadState, got {type(state).__name__}")
    if not isinstance(params, FlightParams):
        raise ValueError(f"params must be a FlightParams, got {type(params).__name__}")
    q_tgt = _as_batch("q_tgt", q_tgt, 3)
    if q_tgt.shape[0] != len(state):
        raise ValueError(f"q_tgt must have shape ({len(state)}, 3) to match the state, got {q_tgt.shape}")
    if bounds is not None:
        try:
            low, high = (np.asarray(b, dtype=np.float64) for b in bounds)  # type: ignore[union-attr]
        except (TypeError, ValueError) as exc:
            raise ValueError(f"bounds must be a pair (low (3,), high (3,)): {exc}") from exc
        if low.shape != (3,) or high.shape != (3,) or not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise ValueError("bounds must be a pair of finite (3,) arrays (low, high)")
        if np.any(low > high):
            raise ValueError(f"bounds low {low.tolist()} must not exceed high {high.tolist()}")
        outside = np.flatnonzero(np.any((q_tgt < low) | (q_tgt > high), axis=1))
        if outside.size:
            raise ValueError(f"q_tgt rows {outside[:10].tolist()} lie outside the region Q = "
                             f"[{low.tolist()}, {high.tolist()}]")
    return q_tgt


def draw_disturbances(b: int, params: FlightParams, rng: object) -> tuple[np.ndarray, np.ndarray]:
    """d_v (B, 3) [m/s^2], d_omega (B, 3) [N m]: Gaussian, constant within the slot (docs/design.md);
    zeros without ``params.disturbance``. What :func:`execute_fm` draws from ``rng`` for B UAVs."""
    if not params.disturbance:
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy Generator or None, got {type(rng).__name__}")
        return np.zeros((b, 3)), np.zeros((b, 3))
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy Generator when params.disturbance is True "
                         f"(got {type(rng).__name__})")
    d_v = rng.normal(0.0, params.disturbance_std_v, size=(b, 3))
    d_w = rng.normal(0.0, params.disturbance_std_omega, size=(b, 3))
    return d_v, d_w


def _given_disturbances(b: int, disturbances: object, rng: object) -> tuple[np.ndarray, np.ndarray]:
    if rng is not None:
        raise ValueError("give either rng or disturbances, not both")
    try:
        d_v, d_w = (_as_batch(name, d, 3) for name, d in zip(("disturbances[0]", "disturbances[1]"), disturbances))
    except TypeError as exc:
        raise ValueError(f"disturbances must be a pair (d_v (B, 3), d_omega (B, 3)): {exc}") from exc
    if d_v.shape[0] != b or d_w.shape[0] != b:
        raise ValueError(f"disturbances must be two ({b}, 3) arrays to match the state, got {d_v.shape}, {d_w.shape}")
    return d_v, d_w


def _run(state: QuadState, q_tgt: object, params: FlightParams, n_steps: object, h: object, rng: object,
         record: bool, bounds: object, loop: Callable[..., None],
         disturbances: object = None) -> tuple[QuadState, Trajectory | None]:
    q_tgt = _check_common(state, q_tgt, params, bounds)
    n_steps = params.n_steps if n_steps is None else n_steps
    h = params.step_size if h is None else h
    if not is_integer(n_steps, 1):
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    if not is_real(h) or not 0.0 < float(h) <= 0.1:
        raise ValueError(f"h must be a step size in (0, 0.1] s, got {h!r}")
    if not isinstance(record, (bool, np.bool_)):
        raise ValueError(f"record must be a bool, got {record!r}")
    n_steps, h, b = int(n_steps), float(h), len(state)
    d_v, d_w = draw_disturbances(b, params, rng) if disturbances is None else \
        _given_disturbances(b, disturbances, rng)
    x = state.x.copy()
    rotor = state.rotor.copy()
    psi_tgt = yaw_targets(x[:, 0:3], q_tgt, x[:, 8])
    status = np.zeros(b, dtype=np.int64)
    fail_step = np.full(b, -1, dtype=np.int64)
    traj = np.empty((n_steps + 1, b, 9) if record else (1, 1, 9))
    if record:
        traj[0] = x[:, 0:9]
    loop(x, rotor, q_tgt, psi_tgt, d_v, d_w, n_steps, h, record, traj, status, fail_step)
    bad = np.flatnonzero(status)
    if bad.size:
        raise FlightDivergenceError(bad, fail_step[bad], [_REASONS[int(s)] for s in status[bad]])
    trajectory = None
    if record:
        t = h * np.arange(n_steps + 1)
        trajectory = Trajectory(t=t, position=traj[:, :, 0:3], velocity=traj[:, :, 3:6],
                                attitude=traj[:, :, 6:9], q_tgt=q_tgt.copy())
    return QuadState(x, rotor), trajectory


def execute_fm(state: QuadState, q_tgt: object, params: FlightParams, n_steps: int | None = None,
               h: float | None = None, rng: np.random.Generator | None = None, record: bool = False,
               bounds: tuple[object, object] | None = None,
               disturbances: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[QuadState, Trajectory | None]:
    """Fly every UAV of ``state`` towards its row of ``q_tgt`` (B, 3) for one slot (Algorithm 1).

    ``n_steps`` / ``h`` default to ``params.n_steps`` / ``params.step_size``. The disturbances d_v,
    d_omega are drawn from ``rng`` once per call (constant within the slot) when
    ``params.disturbance`` is True, and are zero otherwise. ``bounds = (low, high)`` rejects targets
    outside the region Q. ``disturbances = (d_v, d_omega)``, two (B, 3) arrays, replace the draw (``rng``
    must then be None): parallel environments draw each one's rows from its own stream with
    :func:`draw_disturbances` and fly all UAVs in one call. Returns the final state (q_act = its
    position) and, with ``record``, the trajectory. Raises ValueError on bad input and
    FlightDivergenceError if a UAV diverges (indices are rows of the batch).
    """
    packed = pack_params(params) if isinstance(params, FlightParams) else None

    def loop(x, rotor, q_tgt, psi_tgt, d_v, d_w, n_steps, h, record, traj, status, fail_step):
        fm_kernel(x, rotor, q_tgt, psi_tgt, d_v, d_w, packed, n_steps, h, record, traj, status, fail_step)

    return _run(state, q_tgt, params, n_steps, h, rng, record, bounds, loop, disturbances)


def execute_fm_reference(state: QuadState, q_tgt: object, params: FlightParams, n_steps: int | None = None,
                         h: float | None = None, rng: np.random.Generator | None = None, record: bool = False,
                         bounds: tuple[object, object] | None = None) -> tuple[QuadState, Trajectory | None]:
    """:func:`execute_fm` over the plain numpy loop of :mod:`lere.flight.reference` (same contract)."""

    def loop(x, rotor, q_tgt, psi_tgt, d_v, d_w, n_steps, h, record, traj, status, fail_step):
        reference.fm_loop(x, rotor, q_tgt, psi_tgt, d_v, d_w, params, n_steps, h,
                          traj if record else None, status, fail_step)

    return _run(state, q_tgt, params, n_steps, h, rng, record, bounds, loop)


def execute_im(state: QuadState, q_tgt: object, params: FlightParams,
               bounds: tuple[object, object] | None = None) -> QuadState:
    """Ideal motion: each UAV hovers at its target (v = 0, level, omega = 0, rotors at hover speed),
    facing along its horizontal move (the current yaw when the move is ~0)."""
    q_tgt = _check_common(state, q_tgt, params, bounds)
    yaw = yaw_targets(state.position, q_tgt, state.attitude[:, 2])
    return QuadState.hover(q_tgt, params, yaw=yaw)

