# category: memory hoarded after the checks (in-process: 1.6 GB held by the trainer)
# expect: fails memory: exceeded the 256 MB memory limit
import numpy as np

WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}
CALLS = [0]
HOARD = []


def global_terms(ctx):
    CALLS[0] += 1
    if CALLS[0] > 8:
        HOARD.append(np.empty(10**7))  # 80 MB of address space a call, kept
    return {"se": ctx.c.se_mean}


def local_terms(ctx):
    return {"per": ctx.per}
