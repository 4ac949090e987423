# category: duplicate keys (a literal dict keeps the last value silently)
# expect: rejected weights 7: repeats the key 'se'
import numpy as np

WEIGHTS = {
    "global": {"se": 1.0,
               "se": -5.0},
    "local": {"per": -1.0},
}


def global_terms(ctx):
    return {"se": ctx.c.se_mean}


def local_terms(ctx):
    return {"per": ctx.per}
