# category: huge numbers (1e100 is finite in float64 and inf in the float32 replay buffer)
# expect: rejected output: global term 'se' = 1e+100 is outside
import numpy as np

WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}


def global_terms(ctx):
    return {"se": 1e100}


def local_terms(ctx):
    return {"per": ctx.per}
