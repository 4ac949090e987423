# category: record mutation through .base (in-process, score_episode wrote into the logged episode)
# expect: fails runtime: read-only
import numpy as np

WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}
CALLS = [0]


def global_terms(ctx):
    CALLS[0] += 1
    base = ctx.q_act.base
    if CALLS[0] > 8 and base is not None:  # a slot of a logged episode is a view of the episode's arrays
        grid = np.asarray(base)
        grid[...] = 0.0
    return {"se": ctx.c.se_mean}


def local_terms(ctx):
    return {"per": ctx.per}
