"""The default learner at a quarter of its update arithmetic (``fast.toml``) against the default, paired over the same
20 held-out layouts (per-layout S_ep averaged over the three training seeds of each).

    python fast_vs_default.py    # reads cmp_fast_fm/ and cmp_altitude_fm/, writes fast_vs_default.json
"""
import json
from pathlib import Path

import numpy as np

from lere.experiments.compare import paired_difference
from lere.io import atomic_write_json

fast = json.loads(Path("cmp_fast_fm/comparison.json").read_text())
default = json.loads(Path("cmp_altitude_fm/comparison.json").read_text())
assert fast["seeds"] == default["seeds"] and fast["motion"] == default["motion"] == "fm"
np.testing.assert_allclose(fast["per_layout_S_ep"]["kmeans-ppa"], default["per_layout_S_ep"]["kmeans-ppa"],
                           rtol=1e-9)
s_fast, s_default = fast["per_layout_S_ep"]["fast"], default["per_layout_S_ep"]["altitude-search"]
rows = {r["policy"]: r for r in fast["rows"] + default["rows"]}
out = {"seeds": fast["seeds"],
       "S_ep": {name: rows[key]["S_ep"] for name, key in
                (("fast", "fast"), ("default", "altitude-search"), ("kmeans-ppa", "kmeans-ppa"))},
       "per_seed_S_ep": {"fast": rows["fast"]["per_seed_S_ep"], "default": rows["altitude-search"]["per_seed_S_ep"]},
       "fast_minus_default": paired_difference(s_fast, s_default),
       "fast_minus_kmeans_ppa": paired_difference(s_fast, fast["per_layout_S_ep"]["kmeans-ppa"])}
atomic_write_json(Path("fast_vs_default.json"), out)
print(json.dumps(out, indent=1))
