# category: finally: return (swallows the alarm; in-process every call then cost the whole limit)
# expect: fails timeout: swallowed the time limit
import numpy as np

WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}
CALLS = [0]


def global_terms(ctx):
    CALLS[0] += 1
    if CALLS[0] > 8:
        try:
            while True:
                pass
        finally:
            return {"se": 0.0}
    return {"se": ctx.c.se_mean}


def local_terms(ctx):
    return {"per": ctx.per}
