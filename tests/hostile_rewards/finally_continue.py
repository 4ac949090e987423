# category: loops in finally (every alarm is swallowed: no timer inside the process can end this)
# expect: fails timeout: killed
import numpy as np

WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}
CALLS = [0]


def global_terms(ctx):
    CALLS[0] += 1
    while CALLS[0] > 8:
        try:
            while True:
                pass
        finally:
            continue
    return {"se": ctx.c.se_mean}


def local_terms(ctx):
    return {"per": ctx.per}
