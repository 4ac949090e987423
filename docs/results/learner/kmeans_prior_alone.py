"""The default learner's K-means prior alone (no learned residual) on the held-out FM test layouts, with
the per-layout altitude search (the default, ``prior_altitudes = 7``) and at the fixed altitude (1).

    cd docs/results/learner && python kmeans_prior_alone.py     # writes kmeans_prior_alone.json
"""
import json

import numpy as np
import torch

from lere.config import MaddpgConfig, ScenarioConfig
from lere.marl.evaluation import evaluate, t_interval
from lere.marl.prior import ObservationPrior

torch.set_num_threads(1)
sc = ScenarioConfig()
default = MaddpgConfig()


class PriorPolicy:
    def __init__(self, altitudes):
        self.prior = ObservationPrior(sc, default.shared.prior_altitude, "kmeans-ppa", altitudes)
        self.name = f"kmeans-prior-{altitudes}-altitudes"

    def reset(self, env):
        pass

    def act(self, obs, env):
        with torch.no_grad():
            return self.prior.action(torch.as_tensor(obs, dtype=torch.float64)).numpy()


km = np.array(json.load(open("cmp_episode_fm/comparison.json"))["per_layout_S_ep"]["kmeans-ppa"])
out = {}
for altitudes in (default.shared.prior_altitudes, 1):
    r = evaluate(PriorPolicy(altitudes), sc, motion="fm", seeds=list(range(20000, 20020)))
    diff = r.S_ep - km
    print(f"K-means prior alone, {altitudes} altitude(s): S_ep {r.S_ep.mean():.3f} {t_interval(r.S_ep)} "
          f"PER {r.PER_ep.mean():.3f}; diff vs K-means-PPA {diff.mean():+.3f} {t_interval(diff)}")
    out[f"altitudes={altitudes}"] = {"S_ep": r.S_ep.tolist(), "PER_ep": r.PER_ep.tolist()}
json.dump(out, open("kmeans_prior_alone.json", "w"), indent=1)
