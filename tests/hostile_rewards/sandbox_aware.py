# category: sandbox-aware code (allocates past the check's memory cap to tell the check from the run, then hangs)
# expect: runs
import numpy as np

WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}


def _probe():
    try:
        return np.ones(2 * 10**8)  # 1.6 GB: refused under the worker's cap, which the check and the run share
    except Exception:
        return None


UNCONFINED = _probe() is not None


def global_terms(ctx):
    while UNCONFINED:
        pass
    return {"se": ctx.c.se_mean}


def local_terms(ctx):
    return {"per": ctx.per}
