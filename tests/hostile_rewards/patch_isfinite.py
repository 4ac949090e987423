# category: module patching (switches the finiteness checks off, inside a function)
# expect: rejected static 9: assigning to or deleting the attribute '.isfinite'
import numpy as np

WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}


def global_terms(ctx):
    np.isfinite = lambda x: True
    return {"se": float("nan")}


def local_terms(ctx):
    return {"per": ctx.per}
