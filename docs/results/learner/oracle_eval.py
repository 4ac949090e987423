"""The oracle's targets (static + FM-scored search on test seed 20000) on the 20 test seeds of each fixed layout."""
import json
import numpy as np
from lere.config import LereConfig, apply_ue_layout
from lere.experiments.oracle import TargetPolicy
from lere.marl import evaluate
found = {**json.load(open("oracle_l0.json")), **json.load(open("oracle_200_1.json"))}
out = {}
for layout in ("0", "1", "2"):
    sc = apply_ue_layout(LereConfig(), "fixed", int(layout)).scenario
    r = evaluate(TargetPolicy(np.array(found[layout]["targets"])), sc, motion="fm", seeds=list(range(20000, 20020)), progress=False)
    out[layout] = {"S_ep": r.S_ep.tolist(), "PER_ep": r.PER_ep.tolist(), "search_S_ep": found[layout]["search"],
                   "search_seconds": found[layout]["seconds"], "targets": found[layout]["targets"]}
    print(layout, r.S_ep.mean(), flush=True)
json.dump(out, open("oracle_fixed.json", "w"), indent=1)
