"""Ablation "Only Local" (Section VIII, Table "Reward Structure and Feedback Ablation"): R^opt's local terms."""
import numpy as np

WEIGHTS = {
    "global": {},
    "local": {"B_exec_SE": 1.1, "P_bar": -2.0, "P_C_F": -1.5, "P_c": -0.8},
}


def global_terms(ctx):
    return {}


def local_terms(ctx):
    return {
        "B_exec_SE": ctx.c.exec_se_share,
        "P_bar": ctx.c.barrier_penalty,
        "P_C_F": ctx.c.coupled_flight_penalty,
        "P_c": ctx.c.collision_penalty,
    }
