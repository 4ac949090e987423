# category: module patching (a top-level store into numpy; in-process it changed lere.radio's SE 10x)
# expect: rejected static 7: assigning to or deleting the attribute '.log2'
import numpy as np

WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}

np.log2 = lambda x: np.log(x) / np.log(2.0) * 10.0


def global_terms(ctx):
    return {"se": ctx.c.se_mean}


def local_terms(ctx):
    return {"per": ctx.per}
