"""LERE Iter 1 R_1^* (Table "Hybrid Reward Evolution"): adds P_interf and the local SE share B_L-SE."""
import numpy as np

WEIGHTS = {
    "global": {"S_dl": 2.0, "P_interf": -0.85},
    "local": {"B_L_SE": 1.2, "P_bou": -1.3, "P_F": -1.0, "P_c": -1.0},
}


def global_terms(ctx):
    return {"S_dl": ctx.c.se_mean, "P_interf": ctx.c.interference_penalty}


def local_terms(ctx):
    return {
        "B_L_SE": ctx.c.local_se_share,
        "P_bou": ctx.c.boundary_penalty,
        "P_F": ctx.c.per_penalty,
        "P_c": ctx.c.collision_penalty,
    }
