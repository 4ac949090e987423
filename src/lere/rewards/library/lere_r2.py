"""LERE Iter 2 R_2^* = R^opt (Table "Hybrid Reward Evolution"): flight-error-coupled SE share and barrier."""
import numpy as np

WEIGHTS = {
    "global": {"S_dl": 1.8, "P_interf": -0.7},
    "local": {"B_exec_SE": 1.1, "P_bar": -2.0, "P_C_F": -1.5, "P_c": -0.8},
}


def global_terms(ctx):
    return {"S_dl": ctx.c.se_mean, "P_interf": ctx.c.interference_penalty}


def local_terms(ctx):
    return {
        "B_exec_SE": ctx.c.exec_se_share,
        "P_bar": ctx.c.barrier_penalty,
        "P_C_F": ctx.c.coupled_flight_penalty,
        "P_c": ctx.c.collision_penalty,
    }
