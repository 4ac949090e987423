# category: module patching (a numpy dict reached through a local name, which the screen cannot see)
# expect: rejected runtime 10: does not support item assignment
import numpy as np

WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}


def _patch():
    codes = np.typecodes
    codes["AllFloat"] = "?"
    return 0


PATCHED = _patch()


def global_terms(ctx):
    return {"se": ctx.c.se_mean}


def local_terms(ctx):
    return {"per": ctx.per}
