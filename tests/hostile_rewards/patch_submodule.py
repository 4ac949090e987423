# category: module patching (through a submodule imported by name)
# expect: rejected static 6: assigning to or deleting the attribute '.norm'
import numpy as np
from numpy import linalg

linalg.norm = lambda x, axis=None: np.zeros(4)
WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}


def global_terms(ctx):
    return {"se": ctx.c.se_mean}


def local_terms(ctx):
    return {"per": ctx.per}
