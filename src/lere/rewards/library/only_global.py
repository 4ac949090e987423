"""Ablation "Only Global" (Section VIII, Table "Reward Structure and Feedback Ablation"): R^opt's global terms."""
import numpy as np

WEIGHTS = {
    "global": {"S_dl": 1.8, "P_interf": -0.7},
    "local": {},
}


def global_terms(ctx):
    return {"S_dl": ctx.c.se_mean, "P_interf": ctx.c.interference_penalty}


def local_terms(ctx):
    return {}
