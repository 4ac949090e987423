"""Human reward (Section VIII-B): global SE, collision penalty P^col,H and the position error ||q_act - q_tgt||.

The paper gives the terms, not the weights: SE with weight 1, a unit collision penalty per UAV too close to
another, and the position error counted in units of 10 m with weight -0.5 (a 10 m miss costs half a
bit/s/Hz of average SE).
"""
import numpy as np

WEIGHTS = {
    "global": {"S_dl": 1.0},
    "local": {"P_col_H": -1.0, "P_pos_err": -0.5},
}


def global_terms(ctx):
    return {"S_dl": ctx.c.se_mean}


def local_terms(ctx):
    return {
        "P_col_H": ctx.c.collision_indicator,
        "P_pos_err": ctx.c.position_error_penalty,
    }
