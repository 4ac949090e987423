"""EUREKA reward (Section VIII-B): the Human terms plus a channel-gain incentive beta_bar, an
effective-interference penalty I^dl and hard boundary penalties.

beta_bar and I^dl are raw (~1e-9 and ~1e-12 W), so both enter on a log scale relative to the noise power:
log10(1 + beta_bar / sigma^2) (about 3) and mean_k log10(1 + I_k^dl / sigma^2) (about 2). Weights are ours.
"""
import numpy as np

WEIGHTS = {
    "global": {"S_dl": 1.0, "beta_bar": 0.2, "I_dl": -0.3},
    "local": {"P_col_H": -1.0, "P_pos_err": -0.5, "P_bou": -1.0},
}


def global_terms(ctx):
    return {
        "S_dl": ctx.c.se_mean,
        "beta_bar": ctx.c.channel_gain_incentive,
        "I_dl": ctx.c.effective_interference_penalty,
    }


def local_terms(ctx):
    return {
        "P_col_H": ctx.c.collision_indicator,
        "P_pos_err": ctx.c.position_error_penalty,
        "P_bou": ctx.c.boundary_penalty,
    }
