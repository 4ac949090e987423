"""The fixed-layout table: the default learner (3 training seeds per layout) against K-means-PPA and the oracle.

    cd docs/results/learner && python fixed_layouts.py      # reads cmp_fixed_l*/ and oracle_fixed.json

Rows: the 300-episode runs of layouts 0, 1, 2 (``cmp_fixed_lL``), then layout 2 trained for 500 episodes
(``cmp_fixed_l2_500ep``).
"""
import json

import numpy as np

oracle = json.load(open("oracle_fixed.json"))
print("| layout seed | default learner [95 % CI] | per training seed | K-means-PPA | Lloyd-PPA | oracle (search) | "
      "learner / oracle | paired diff vs K-means-PPA [95 % CI] |")
print("|---|---|---|---|---|---|---|---|")
for layout, folder, label in (("0", "cmp_fixed_l0", "0"), ("1", "cmp_fixed_l1", "1"), ("2", "cmp_fixed_l2", "2"),
                              ("2", "cmp_fixed_l2_500ep", "2, 500 episodes")):
    rows = {r["policy"]: r for r in json.load(open(f"{folder}/comparison.json"))["rows"]}
    learner, km, lloyd = rows["fixed-FM"], rows["kmeans-ppa"], rows["lloyd-ppa"]
    best = float(np.mean(oracle[layout]["S_ep"]))
    diff = learner["diff_vs_kmeans-ppa"]
    seeds = " / ".join(f"{v:.2f}" for v in learner["per_seed_S_ep"])
    lo, hi = learner["S_ep_ci95"]
    print(f"| {label} | {learner['S_ep']:.2f} [{lo:.2f}, {hi:.2f}] | {seeds} | {km['S_ep']:.2f} | {lloyd['S_ep']:.2f} | "
          f"{best:.2f} | {100 * learner['S_ep'] / best:.1f} % | {diff['mean']:+.2f} [{diff['ci95'][0]:+.2f}, "
          f"{diff['ci95'][1]:+.2f}] |")
