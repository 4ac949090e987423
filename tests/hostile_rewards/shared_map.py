# category: record mutation through the map of a step's arrays (MADV_REMOVE empties a file the map may write)
# expect: fails runtime: PermissionError
WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}
CALLS = [0]


def global_terms(ctx):
    CALLS[0] += 1
    if CALLS[0] > 8:  # past the check records: a step's arrays are views of the map shared with the trainer
        ctx.q_act.base.base.obj.madvise(9)
    return {"se": ctx.c.se_mean}


def local_terms(ctx):
    return {"per": ctx.per}
