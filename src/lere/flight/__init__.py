"""Quadrotor flight execution (Section III): the FM model (rotor lag, 6-DoF dynamics, cascaded
controller, RK4, Algorithm 1) batched over UAVs, and the IM model.

    from lere.flight import QuadState, execute_fm, execute_im
    state = QuadState.hover(q0, params)                 # q0 (B, 3)
    state, traj = execute_fm(state, q_tgt, params, rng=rng, record=True)
"""

from lere.flight.execute import draw_disturbances, execute_fm, execute_fm_reference, execute_im, yaw_targets
from lere.flight.state import FlightDivergenceError, QuadState, Trajectory

__all__ = ["QuadState", "Trajectory", "FlightDivergenceError", "execute_fm", "execute_fm_reference",
           "execute_im", "yaw_targets", "draw_disturbances"]
