"""LERE initial round R_0^* (Table "Hybrid Reward Evolution"): global SE, simple local penalties."""
import numpy as np

WEIGHTS = {
    "global": {"S_dl": 1.3},
    "local": {"P_bou": -0.5, "P_F": -0.7, "P_c": -1.0},
}


def global_terms(ctx):
    return {"S_dl": ctx.c.se_mean}


def local_terms(ctx):
    return {
        "P_bou": ctx.c.boundary_penalty,
        "P_F": ctx.c.per_penalty,
        "P_c": ctx.c.collision_penalty,
    }
