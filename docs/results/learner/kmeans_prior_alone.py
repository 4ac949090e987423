"""The default learner's K-means prior alone (no learned residual) on the held-out FM test layouts.

    cd docs/results/learner && python kmeans_prior_alone.py     # writes kmeans_prior_alone.json
"""
import numpy as np, torch, json
torch.set_num_threads(1)
from lere.config import ScenarioConfig
from lere.marl.prior import ObservationPrior
from lere.marl.evaluation import evaluate, t_interval
sc = ScenarioConfig()
class PriorPolicy:
    def __init__(self, kind, alt): self.p = ObservationPrior(sc, alt, kind); self.name = f"{kind}-prior"
    def reset(self, env): pass
    def act(self, obs, env):
        with torch.no_grad(): return self.p.action(torch.as_tensor(obs, dtype=torch.float64)).numpy()
r = evaluate(PriorPolicy("kmeans-ppa", 0.25), sc, motion="fm", seeds=list(range(20000, 20020)))
km = np.array(json.load(open("cmp_episode_fm/comparison.json"))["per_layout_S_ep"]["kmeans-ppa"])
print("kmeans prior alone", r.S_ep.mean(), t_interval(r.S_ep), "PER", r.PER_ep.mean(), "diff vs KM", (r.S_ep-km).mean(), t_interval(r.S_ep-km))
json.dump({"S_ep": r.S_ep.tolist(), "PER_ep": r.PER_ep.tolist()}, open("kmeans_prior_alone.json", "w"))
