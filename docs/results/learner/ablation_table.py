"""The cumulative ablation from compare runs on the same held-out seeds: rows, step-to-step paired differences.

    python ablation_table.py cmp_ablation_fm cmp_ablation_s0    # writes cmp_ablation_fm/

Each argument is a folder with a ``comparison.json`` of ``python -m lere.experiments.compare`` (or this script's
own merged output); policies are ordered by their label ("0-paper", "1-shared", ...). Steps 1-6 were merged from
three compare runs (steps 1, 4, 5, 6; step 3; step 2) into ``cmp_ablation_fm``; step 0 is ``cmp_ablation_s0``.
The first folder's K-means-PPA row is kept; every other folder's must match it to rounding (later code changes
moved the flight kernel's results by ~1e-13 m).
"""
import argparse
import json
from pathlib import Path

import numpy as np

from lere.experiments.compare import markdown, paired_difference, plot
from lere.io import atomic_write_json, atomic_write_text

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("parts", nargs="+", help="folders holding comparison.json, the first one's reference kept")
parts = [json.loads((Path(p) / "comparison.json").read_text()) for p in parser.parse_args().parts]
first = parts[0]
for part in parts[1:]:
    assert part["seeds"] == first["seeds"] and part["motion"] == first["motion"] == "fm"
    np.testing.assert_allclose(part["per_layout_S_ep"]["kmeans-ppa"], first["per_layout_S_ep"]["kmeans-ppa"],
                               rtol=1e-9)
rows, per_layout, per_layout_per = {}, {}, {}
for part in reversed(parts):           # the first folder's entries win
    rows.update({r["policy"]: r for r in part["rows"]})
    per_layout.update(part["per_layout_S_ep"])
    per_layout_per.update(part["per_layout_PER_ep"])
order = ["kmeans-ppa"] + sorted(k for k in rows if k != "kmeans-ppa")
merged = {"motion": "fm", "seeds": first["seeds"], "reference": "kmeans-ppa", "rows": [rows[k] for k in order],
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
