"""The cumulative ablation from two compare runs on the same held-out seeds: rows, step-to-step paired differences.

    python ablation_table.py    # reads cmp_ablation_a/, _b/ and _c/, writes cmp_ablation_fm/
"""
import json
from pathlib import Path

import numpy as np

from lere.experiments.compare import markdown, paired_difference, plot
from lere.io import atomic_write_json, atomic_write_text

a = json.loads(Path("cmp_ablation_a/comparison.json").read_text())
parts = [json.loads(Path(f"cmp_ablation_{x}/comparison.json").read_text()) for x in "bc"]
for b in parts:
    assert a["seeds"] == b["seeds"] and a["motion"] == b["motion"] == "fm"
    np.testing.assert_array_equal(a["per_layout_S_ep"]["kmeans-ppa"], b["per_layout_S_ep"]["kmeans-ppa"])
rows = {r["policy"]: r for part in (a, *parts) for r in part["rows"]}
order = ["kmeans-ppa"] + sorted(k for k in rows if k != "kmeans-ppa")
per_layout = {k: v for part in (a, *parts) for k, v in part["per_layout_S_ep"].items()}
per_layout_per = {k: v for part in (a, *parts) for k, v in part["per_layout_PER_ep"].items()}
merged = {"motion": "fm", "seeds": a["seeds"], "reference": "kmeans-ppa", "rows": [rows[k] for k in order],
          "per_layout_S_ep": {k: per_layout[k] for k in order}, "per_layout_PER_ep": {k: per_layout_per[k] for k in order}}
steps = order[1:]
merged["step_differences"] = [{"from": prev, "to": cur, "S_ep": paired_difference(per_layout[cur], per_layout[prev]),
                               "PER_ep": paired_difference(per_layout_per[cur], per_layout_per[prev])}
                              for prev, cur in zip(steps, steps[1:])]
out = Path("cmp_ablation_fm")
atomic_write_json(out / "comparison.json", merged)
lines = ["", "| step | S_ep change [95 % CI] | PER_ep change [95 % CI] |", "|---|---|---|"]
for d in merged["step_differences"]:
    s, p = d["S_ep"], d["PER_ep"]
    lines.append(f"| {d['from']} -> {d['to']} | {s['mean']:+.2f} [{s['ci95'][0]:+.2f}, {s['ci95'][1]:+.2f}] | "
                 f"{p['mean']:+.3f} [{p['ci95'][0]:+.3f}, {p['ci95'][1]:+.3f}] |")
table = markdown(merged) + "\n".join(lines) + "\n"
atomic_write_text(out / "comparison.md", table)
plot(merged, out / "comparison.png")
print(table)
