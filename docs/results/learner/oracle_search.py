"""The oracle of `lere reproduce` (static stage, then FM-scored differential evolution) on each fixed layout,
searched from the initial state of test seed 20000. Arguments: static generations, FM generations, layouts.

    python oracle_search.py 200 1 0 && mv oracle_200_1.json oracle_l0.json
    python oracle_search.py 200 1 1,2                      # writes oracle_200_1.json
    python oracle_eval.py                                  # the winners on the 20 test seeds: oracle_fixed.json
"""
import dataclasses, json, sys, time
from pathlib import Path
import numpy as np
from lere.config import LereConfig, apply_ue_layout
from lere.experiments.core import ReproContext
from lere.experiments.oracle import TargetPolicy, search_layout
from lere.experiments.presets import get_preset
from lere.marl import evaluate
static_gen, fm_gen = int(sys.argv[1]), int(sys.argv[2])
layouts = [int(x) for x in sys.argv[3].split(",")]
out = {}
for layout in layouts:
    base = apply_ue_layout(LereConfig(), "fixed", layout)
    preset = dataclasses.replace(get_preset("paper"), oracle_generations=fm_gen, oracle_static_generations=static_gen)
    ctx = ReproContext(preset=preset, base=base, out=Path("/tmp/oracle"), seed=0, progress=False)
    t = time.perf_counter()
    targets, best, kmeans, n = search_layout(ctx, 20000)
    test = evaluate(TargetPolicy(targets), base.scenario, motion="fm", seeds=list(range(20000, 20005)), progress=False)
    out[layout] = dict(search=best, kmeans=kmeans, test_mean=float(test.S_ep.mean()), test=test.S_ep.tolist(), evals=n,
                       seconds=time.perf_counter() - t, targets=targets.tolist())
    print(layout, {k: v for k, v in out[layout].items() if k != "targets"}, flush=True)
Path(f"oracle_{static_gen}_{fm_gen}.json").write_text(json.dumps(out, indent=1))
