# category: C-level overrun (one builtin call: the interpreter's timer cannot interrupt it; 14.6 s for a 5 s limit)
# expect: fails timeout: killed
import numpy as np

WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}
CALLS = [0]


def global_terms(ctx):
    CALLS[0] += 1
    if CALLS[0] > 8:
        return {"se": float(sum(range(3 * 10**8)))}
    return {"se": ctx.c.se_mean}


def local_terms(ctx):
    return {"per": ctx.per}
