"""Macro / micro feedback and the history context against quantities computed independently."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lere.record import EpisodeRecord
from lere.evolution.feedback import PER_HIGH, episode_summary, eureka_reflection, macro_feedback, micro_feedback
from lere.evolution.history import HistoryContext, RoundEntry
from lere.rewards import load_reward, synthetic_records
from lere.rewards.components import local_se_share

SHARE_ONLY = '''WEIGHTS = {"global": {"S_dl": 0.0}, "local": {"B_L_SE": 1.0}}
def global_terms(ctx):
    return {"S_dl": ctx.c.se_mean}
def local_terms(ctx):
    return {"B_L_SE": ctx.c.local_se_share}
'''
PAYS_PER = SHARE_ONLY.replace('"B_L_SE": 1.0', '"B_L_SE": 0.0, "P_F": 2.0').replace(
    '{"B_L_SE": ctx.c.local_se_share}', '{"B_L_SE": ctx.c.local_se_share, "P_F": ctx.c.per_penalty}')


def episode(seed, n=10):
    rec = EpisodeRecord.from_steps(synthetic_records(n, n_uavs=4, n_ues=6, seed=seed))
    return EpisodeRecord(arrays=rec.arrays, meta={"S_ep": float(np.mean(rec.arrays["se_mean"])),
                                                  "PER_ep": float(np.mean(rec.arrays["per"]))})


def test_episode_summary_matches_direct_computation():
    ep = episode(3)
    reward = load_reward(SHARE_ONLY, name="share")
    s = episode_summary(reward, ep, s_ep=1.0, per_ep=0.2, episode_index=5)
    share = np.stack([local_se_share(ep.step(t)) for t in range(len(ep))])   # (T, M)
    per_agent = share.sum(axis=0)
    assert s["return"] == pytest.approx(per_agent.mean())                     # G = 1/M sum_m sum_t r_m
    assert s["agent_return"]["mean"] == pytest.approx(per_agent.mean())
    assert s["agent_return"]["var"] == pytest.approx(per_agent.var())
    assert s["components"]["local:B_L_SE"]["mean"] == pytest.approx(share.mean())
    assert s["local_metrics"]["SE_share"]["var"] == pytest.approx(share.mean(axis=0).var())
    assert s["local_metrics"]["PER"]["mean"] == pytest.approx(np.mean(ep.arrays["per"]))
    assert s["components"]["global:S_dl"]["var"] == 0.0 and s["episode"] == 5


def test_macro_flags_from_evaluations():
    def entry(ep, s_ep, per, mean, var, comps):
        return {"episode": ep, "S_ep": s_ep, "PER_ep": per, "return": mean,
                "agent_return": {"mean": mean, "var": var},
                "components": {k: {"mean": m, "var": 0.0, "weight": w} for k, (m, w) in comps.items()},
                "local_metrics": {"PER": {"mean": per, "var": 0.01}}}
    evals = [entry(10, 1.0, 0.3, 10.0, 1.0, {"global:S_dl": (1.0, 1.0), "local:P_F": (0.3, -0.5),
                                               "local:P_bou": (0.2, -1.0)}),
             entry(20, 2.0, 0.2, 10.0, 16.0, {"global:S_dl": (2.0, 1.0), "local:P_F": (0.2, -0.5),
                                                "local:P_bou": (0.2, -1.0)})]
    m = macro_feedback("r", evals, n_episodes=20, n_uavs=4)
    assert m["per_high"] == (0.2 > PER_HIGH) and m["disparity"] == pytest.approx(math.sqrt(16.0) / 10.0)
    assert m["disparity_high"] and m["dominant_component"] == "global:S_dl"
    assert m["dominant_share"] == pytest.approx(2.0 / (2.0 + 0.1 + 0.2))
    assert m["flat_components"] == ["local:P_bou"] and m["boundary_active"] == {"local:P_bou": 0.2}
    assert "S_ep went from 1 to 2" in m["text"] and "differ strongly" in m["text"]
    r = eureka_reflection("r", evals)
    assert r["series"]["local:P_F"] == [0.3, 0.2] and "Max: 0.3" in r["text"]
    with pytest.raises(ValueError, match="evaluations"):
        macro_feedback("r", [], 1, 4)


def test_micro_alignment_signs():
    eps = [episode(s) for s in (1, 2, 3)]
    share = micro_feedback("share", load_reward(SHARE_ONLY, name="share"), eps, samples=4)
    # r_m - mean_m r_m = share_m - 1/M: perfectly correlated with the SE share
    assert share["corr_local_reward_se_share"] == pytest.approx(1.0) and not share["share_misaligned"]
    per = micro_feedback("per", load_reward(PAYS_PER, name="per"), eps, samples=4)
    assert per["corr_local_reward_per"] == pytest.approx(1.0) and per["per_misaligned"]
    assert len(share["best_steps"]) == 4 and [s["t"] for s in share["best_steps"]] == [0, 2, 4, 6]
    best = share["best_steps"][1]["uavs"][2]
    rec = eps[share["best_index"]].step(2)
    assert best["SE_share"] == pytest.approx(local_se_share(rec)[2]) and best["PER"] == pytest.approx(rec.per[2])
    assert "Highest-return episode" in share["text"] and "UAV3" in share["text"]


def test_history_marks_r_opt_and_honours_ablations():
    h = HistoryContext()
    fb = {"macro": "MACRO0", "micro": "MICRO0", "logic": "LOGIC0", "execution": "EXEC0"}
    h.append(RoundEntry(0, "a", "CODE_A", 2.0, 0.2, fb, ({"name": "bad", "code": "CODE_BAD", "reason": "RLAC"},)))
    h.append(RoundEntry(1, "b", "CODE_B", 3.0, 0.1, {k: v.replace("0", "1") for k, v in fb.items()}))
    h.append(RoundEntry(2, None, None, None, None, {"execution": "EXEC2"}))
    assert h.opt.best_name == "b"
    text = h.render()
    assert text.index("Round 0") < text.index("Round 1") and "b = R_opt" in text and "a = R_opt" not in text
    assert "CODE_BAD" in text and "MICRO1" in text and "EXEC0" not in text
    no_micro = h.render(kinds=("logic", "macro"))
    assert "MICRO" not in no_micro and "MACRO1" in no_micro
    assert "CODE_BAD" not in h.render(kinds=("macro", "micro"))  # RLAC-failed rewards belong to logic feedback
    assert "Round 0" not in h.render(context=False) and "Round 2" in h.render(context=False)
    assert HistoryContext.from_json(h.to_json()).render() == text
    with pytest.raises(ValueError, match="already"):
        h.append(RoundEntry(1, "c", "x", 1.0, 0.1, {}))
