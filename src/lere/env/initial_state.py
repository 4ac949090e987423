"""An episode's start (docs/design.md "Environment"): the fixed user layout and the UAVs' initial flight state.

Positions uniform in Q, redrawn by rejection until all pairs are at least d_min apart; horizontal velocity in a
uniform random direction with speed U(0, max_initial_speed) (a horizontal transit: vertical speeds above the
climb/descent caps would be unphysical); level attitude with uniform random yaw, zero body rates; rotors at hover
speed.
"""

from __future__ import annotations

import numpy as np

from lere.config import ScenarioConfig
from lere.flight import QuadState

__all__ = ["fixed_ue_layout", "draw_positions", "initial_state"]

_PLACEMENT_TRIES = 10_000
_LAYOUT_STREAM = 0x1A70  # keeps the fixed layout's stream apart from any episode seed's


def fixed_ue_layout(config: ScenarioConfig) -> np.ndarray:
    """The UE positions (K,2) of ``ue_layout = "fixed"``: uniform in the area, drawn from ``layout_seed`` alone."""
    rng = np.random.default_rng(np.random.SeedSequence([config.layout_seed, _LAYOUT_STREAM]))
    return rng.uniform(0.0, config.area_size, size=(config.n_ues, 2))


def draw_positions(config: ScenarioConfig, rng: np.random.Generator) -> np.ndarray:
    """Uniform positions (M,3) in Q, redrawn until every pair is at least d_min apart."""
    low = np.asarray(config.region_low, dtype=np.float64)
    high = np.asarray(config.region_high, dtype=np.float64)
    m = config.n_uavs
    d_min = config.min_separation
    for _ in range(_PLACEMENT_TRIES):
        q0 = rng.uniform(low, high, size=(m, 3))
        diff = q0[:, None, :] - q0[None, :, :]
        dist = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff)) + np.diag(np.full(m, np.inf))
        if dist.min() >= d_min:
            return q0
    raise ValueError(f"could not place {m} UAVs in Q at least min_separation = {d_min} m apart in "
                     f"{_PLACEMENT_TRIES} draws; enlarge Q or lower min_separation")


def initial_state(config: ScenarioConfig, rng: np.random.Generator, q0: np.ndarray | None = None,
                  v0: np.ndarray | None = None) -> QuadState:
    """The M UAVs' initial state from ``rng``; ``q0`` (M,3) / ``v0`` (M,3) fix the positions / velocities.

    Speed, heading and yaw are drawn even when ``v0`` is given, so that fixing the velocities leaves the yaws
    those of the same seed without them.
    """
    m = config.n_uavs
    q0 = draw_positions(config, rng) if q0 is None else q0
    speed = rng.uniform(0.0, config.max_initial_speed, size=m)
    heading = rng.uniform(-np.pi, np.pi, size=m)
    yaw = rng.uniform(-np.pi, np.pi, size=m)
    if v0 is None:
        v0 = np.column_stack([speed * np.cos(heading), speed * np.sin(heading), np.zeros(m)])
    x = np.zeros((m, 12))
    x[:, 0:3] = q0
    x[:, 3:6] = v0
    x[:, 8] = yaw
    return QuadState(x, np.full((m, 4), config.flight.hover_rotor_speed))
