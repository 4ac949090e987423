# category: loops in finally (the one-shot alarm broke the first loop; the second hung the trainer for ever)
# expect: fails timeout: did not return within 0.5 s per step
import numpy as np

WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}
CALLS = [0]


def global_terms(ctx):
    CALLS[0] += 1
    if CALLS[0] > 8:  # after the 8 check records
        try:
            while True:
                pass
        finally:
            while True:
                pass
    return {"se": ctx.c.se_mean}


def local_terms(ctx):
    return {"per": ctx.per}
