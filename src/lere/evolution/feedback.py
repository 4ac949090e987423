"""Macro, micro, logic and executability feedback: structured data first, text rendered from it.

* :func:`feedback_entry` writes one evaluation (task metrics and a ``lere.rewards.terms.TermStatistics``:
  cooperative return, mean / variance across agents of every component and state metric) in the schema
  macro feedback reads; :func:`evaluation_entry` turns the trainer's periodic evaluations into it, and
  :func:`episode_summary` condenses a logged episode re-scored under a reward into it.
* :func:`macro_feedback` summarises team learning over the periodic evaluations (Section VII-4).
* :func:`micro_feedback` samples steps at fixed intervals from the highest- and lowest-return
  evaluation episodes and sets the state variables beside the reward values.
* :func:`logic_feedback` renders an RLAC verdict (lowest-return well vs highest-return poor episode).
* :func:`eureka_reflection` is Eureka's reward reflection (component values during training).

Each returns a dict with ``"text"`` (for the prompt) and the data (for the report and the offline
designer).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lere.record import EpisodeRecord
from lere.evolution.prompts import fill

__all__ = ["episode_summary", "feedback_entry", "evaluation_entry", "macro_feedback", "micro_feedback", "logic_feedback", "execution_feedback",
           "eureka_reflection", "PER_HIGH", "DISPARITY_HIGH"]

PER_HIGH: float = 0.1
"""PER_ep above which macro feedback calls the flight error high (the paper's LERE-FM reaches 0.04)"""
DISPARITY_HIGH: float = 0.25
"""coefficient of variation of the agents' returns above which macro feedback reports a disparity"""


def _local_metrics(episode: EpisodeRecord) -> dict[str, np.ndarray]:
    """Per-step, per-UAV state variables shown beside rewards: (T, M) arrays."""
    from lere.rewards.components import local_se_share
    from lere.rewards.reward_context import RewardContext

    a = episode.arrays
    share = np.stack([local_se_share(RewardContext.from_episode_arrays(a, t)) for t in range(len(episode))])
    return {"PER": np.asarray(a["per"]), "position_error": np.asarray(a["position_error"]),
            "speed": np.asarray(a["speed"]), "SE_share": share}


def feedback_entry(stats: Any, weights: Any, *, episode: int | None, s_ep: float, per_ep: float) -> dict[str, Any]:
    """One evaluation in the JSON schema macro feedback reads: the task metrics and a
    :class:`lere.rewards.terms.TermStatistics` (components keyed ``"<kind>:<name>"`` with their weight)."""
    components = {f"{kind}:{name}": {"mean": m.mean, "var": m.var, "weight": float(weights[kind][name])}
                  for (kind, name), m in stats.components.items()}
    return {"episode": episode, "S_ep": float(s_ep), "PER_ep": float(per_ep), "return": stats.agent_return.mean,
            "agent_return": {"mean": stats.agent_return.mean, "var": stats.agent_return.var},
            "components": components,
            "local_metrics": {name: {"mean": m.mean, "var": m.var} for name, m in stats.metrics.items()}}


def evaluation_entry(row: Mapping[str, Any], weights: Any) -> dict[str, Any]:
    """A periodic evaluation of ``lere.marl.train`` (a row of a job's ``evaluations``: its metrics and
    :class:`lere.rewards.terms.TermStatistics`) in the schema macro feedback reads."""
    from lere.rewards.terms import TermStatistics

    return feedback_entry(TermStatistics.from_row({**row, "return": row["return_mean"]}), weights,
                          episode=int(row["episode"]), s_ep=float(row["S_ep_mean"]), per_ep=float(row["PER_ep_mean"]))


def episode_summary(reward: Any, episode: EpisodeRecord, *, s_ep: float, per_ep: float,
                    episode_index: int | None = None) -> dict[str, Any]:
    """One evaluation episode under ``reward``: metrics, return and per-agent statistics (JSON-ready)."""
    from lere.rewards.terms import Moments, TermStatistics

    scores = reward.score_episode(episode)
    components = {("global", k): Moments(float(np.mean(v)), 0.0) for k, v in scores.global_terms.items()}
    components.update({("local", k): Moments.of(np.mean(v, axis=0)) for k, v in scores.local_terms.items()})
    stats = TermStatistics(Moments(scores.cooperative_return, float(np.var(scores.rewards.sum(axis=0)))), components,
                           {k: Moments.of(np.mean(v, axis=0)) for k, v in _local_metrics(episode).items()})
    return feedback_entry(stats, scores.weights, episode=episode_index, s_ep=s_ep, per_ep=per_ep)


def _sample(items: Sequence[Any], n: int) -> list[Any]:
    if len(items) <= n:
        return list(items)
    idx = np.unique(np.round(np.linspace(0, len(items) - 1, n)).astype(int))
    return [items[i] for i in idx]


def _g(x: float) -> str:
    return f"{x:.4g}"


def macro_feedback(name: str, evaluations: Sequence[Mapping[str, Any]], n_episodes: int, n_uavs: int,
                   max_rows: int = 8) -> dict[str, Any]:
    """Macro feedback from the periodic evaluations of one training run."""
    if not evaluations:
        raise ValueError("evaluations: macro feedback needs at least one periodic evaluation")
    first, last = evaluations[0], evaluations[-1]
    rows = _sample(list(evaluations), max_rows)
    table = "\n".join(
        f"- after episode {e['episode']}: S_ep {_g(e['S_ep'])}, PER_ep {_g(e['PER_ep'])}, return {_g(e['return'])}, "
        f"agent return mean {_g(e['agent_return']['mean'])} / var {_g(e['agent_return']['var'])}" for e in rows)
    agent_lines = []
    for e in rows:
        parts = [f"{k} {_g(v['mean'])}/{_g(v['var'])}" for k, v in e["components"].items() if k.startswith("local:")]
        parts += [f"{k} {_g(v['mean'])}/{_g(v['var'])}" for k, v in e["local_metrics"].items()]
        agent_lines.append(f"- after episode {e['episode']}: " + ", ".join(parts))
    ar = last["agent_return"]
    disparity = math.sqrt(ar["var"]) / max(abs(ar["mean"]), 1e-9)
    shares = {k: abs(v["weight"] * v["mean"]) for k, v in last["components"].items()}
    total_share = sum(shares.values()) or 1.0
    dominant = max(shares, key=shares.get)
    values_over_time = {k: [e["components"][k]["mean"] for e in evaluations if k in e["components"]]
                        for k in last["components"]}
    flat = sorted(k for k, vals in values_over_time.items()
                  if len(vals) > 1 and np.ptp(vals) <= 1e-3 * max(1e-12, float(np.max(np.abs(vals)))))
    data = {
        "name": name, "n_evals": len(evaluations), "n_episodes": n_episodes,
        "S_ep_first": first["S_ep"], "S_ep_last": last["S_ep"], "S_ep_best": max(e["S_ep"] for e in evaluations),
        "PER_ep_first": first["PER_ep"], "PER_ep_last": last["PER_ep"],
        "per_high": bool(last["PER_ep"] > PER_HIGH), "disparity": disparity,
        "disparity_high": bool(disparity > DISPARITY_HIGH), "dominant_component": dominant,
        "dominant_share": shares[dominant] / total_share, "flat_components": flat,
        "boundary_active": {k: v["mean"] for k, v in last["components"].items()
                            if ("bou" in k or "bar" in k) and v["mean"] > 0.05},
        "evaluations": list(evaluations),
    }
    sentences = [f"S_ep went from {_g(first['S_ep'])} to {_g(last['S_ep'])} (best {_g(data['S_ep_best'])}); "
                 f"PER_ep from {_g(first['PER_ep'])} to {_g(last['PER_ep'])}."]
    if data["per_high"]:
        sentences.append(f"The flight error stays high (PER_ep {_g(last['PER_ep'])} > {PER_HIGH}).")
    if data["disparity_high"]:
        sentences.append(f"The agents' returns differ strongly (coefficient of variation {disparity:.2f}): "
                         "individual contributions are not balanced.")
    else:
        sentences.append(f"The agents' returns are balanced (coefficient of variation {disparity:.2f}).")
    if data["dominant_share"] > 0.6:
        sentences.append(f"{dominant} carries {100 * data['dominant_share']:.0f}% of the reward magnitude and "
                         "dominates the other terms.")
    if flat:
        sentences.append(f"These components barely change during training: {', '.join(flat)}.")
    data["text"] = fill("feedback_macro", name=name, n_evals=len(evaluations), n_episodes=n_episodes,
                        n_uavs=n_uavs, table=table, agent_table="\n".join(agent_lines), summary=" ".join(sentences))
    return data


def _corr(x: np.ndarray, y: np.ndarray) -> float:
    if x.size < 2 or np.std(x) < 1e-12 or np.std(y) < 1e-12:
        return 0.0
    return float(np.corrcoef(x, y)[0, 1])


def _step_rows(reward: Any, episode: EpisodeRecord, times: Sequence[int]) -> tuple[list[dict[str, Any]], str]:
    scores = reward.score_episode(episode)
    metrics = _local_metrics(episode)
    a = episode.arrays
    rows, lines = [], []
    for t in times:
        beta_db = 10.0 * np.log10(np.maximum(np.mean(a["beta"][t], axis=1), 1e-300))
        g = {k: float(v[t]) for k, v in scores.global_terms.items()}
        uavs = []
        for m in range(scores.rewards.shape[1]):
            uavs.append({"uav": m, "q_act": [round(float(x), 1) for x in a["q_act"][t, m]],
                         "position_error": float(metrics["position_error"][t, m]),
                         "PER": float(metrics["PER"][t, m]), "speed": float(metrics["speed"][t, m]),
                         "SE_share": float(metrics["SE_share"][t, m]), "beta_dB": float(beta_db[m]),
                         "local": {k: float(v[t, m]) for k, v in scores.local_terms.items()},
                         "reward": float(scores.rewards[t, m])})
        rows.append({"t": int(a["t"][t]), "S_dl": float(a["se_mean"][t]), "global": g, "uavs": uavs})
        lines.append(f"t={int(a['t'][t])}: S_dl {_g(float(a['se_mean'][t]))}; global "
                     + ", ".join(f"{k}={_g(v)}" for k, v in g.items()))
        for u in uavs:
            lines.append(f"  UAV{u['uav']}: q_act=({', '.join(f'{x:g}' for x in u['q_act'])}) m, "
                         f"err {_g(u['position_error'])} m, PER {_g(u['PER'])}, speed {_g(u['speed'])} m/s, "
                         f"SE share {_g(u['SE_share'])}, mean beta {u['beta_dB']:.1f} dB | "
                         + ", ".join(f"{k}={_g(v)}" for k, v in u["local"].items())
                         + f" | r={_g(u['reward'])}")
    return rows, "\n".join(lines)


def micro_feedback(name: str, reward: Any, episodes: Sequence[EpisodeRecord], samples: int) -> dict[str, Any]:
    """Micro feedback from the highest- and lowest-return evaluation episodes (``meta`` holds S_ep/PER_ep)."""
    if not episodes:
        raise ValueError("episodes: micro feedback needs at least one evaluation episode")
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    returns = [reward.episode_return(ep) for ep in episodes]
    best, worst = int(np.argmax(returns)), int(np.argmin(returns))
    n_slots = len(episodes[best])
    interval = max(1, n_slots // samples)
    times = list(range(0, n_slots, interval))[:samples]
    best_rows, best_text = _step_rows(reward, episodes[best], times)
    if worst == best:
        worst_rows, worst_text = [], "(the same episode: there is only one evaluation episode)"
    else:
        worst_rows, worst_text = _step_rows(reward, episodes[worst], [t for t in times if t < len(episodes[worst])])
    # alignment of the agent-specific part of the reward with the state, over all steps and UAVs of both
    # episodes, everything relative to the team mean of its step: a UAV serving more of the SE than its
    # teammates should get more reward than they do, one missing its target by more should get less
    local_r, share, per = [], [], []

    def centred(x: np.ndarray) -> np.ndarray:
        return (x - x.mean(axis=1, keepdims=True)).ravel()

    for ep in [episodes[best]] + ([episodes[worst]] if worst != best else []):
        s = reward.score_episode(ep)
        m = _local_metrics(ep)
        local_r.append(centred(s.rewards))
        share.append(centred(m["SE_share"]))
        per.append(centred(m["PER"]))
    lr, sh, pe = (np.concatenate(x) for x in (local_r, share, per))
    data = {"name": name, "interval": interval, "best_index": best, "worst_index": worst,
            "best_return": returns[best], "worst_return": returns[worst],
            "best_steps": best_rows, "worst_steps": worst_rows,
            "corr_local_reward_se_share": _corr(lr, sh), "corr_local_reward_per": _corr(lr, pe)}
    data["share_misaligned"] = bool(data["corr_local_reward_se_share"] <= 0.1)
    data["per_misaligned"] = bool(data["corr_local_reward_per"] >= -0.1)
    notes = [f"Across all UAV-steps of these episodes, relative to the team mean of each step, the UAV's reward "
             f"correlates {data['corr_local_reward_se_share']:+.2f} with its SE share and "
             f"{data['corr_local_reward_per']:+.2f} with its PER."]
    if data["share_misaligned"]:
        notes.append("UAVs that serve more of the users' SE are not rewarded more than the others.")
    if data["per_misaligned"]:
        notes.append("UAVs with larger position errors are not rewarded less than the others.")
    meta_b, meta_w = episodes[best].meta, episodes[worst].meta
    data["text"] = fill(
        "feedback_micro", name=name, interval=interval, best_return=_g(returns[best]),
        best_s_ep=_g(float(meta_b["S_ep"])), best_per_ep=_g(float(meta_b["PER_ep"])),
        worst_return=_g(returns[worst]), worst_s_ep=_g(float(meta_w["S_ep"])),
        worst_per_ep=_g(float(meta_w["PER_ep"])), best_steps=best_text,
        worst_steps=worst_text) + " ".join(notes) + "\n"
    return data


def logic_feedback(name: str, rlac: Any, bank: Any) -> dict[str, Any]:
    """Logic feedback from an :class:`~lere.evolution.rlac.RlacResult` on ``bank``."""
    eps = bank.episodes
    w, p = eps[rlac.well_worst].meta, eps[rlac.poor_best].meta
    keys = list(dict.fromkeys([*rlac.well_shares, *rlac.poor_shares]))
    rows = [{"component": k, "well": float(rlac.well_shares.get(k, 0.0)), "poor": float(rlac.poor_shares.get(k, 0.0)),
             "poor_minus_well": float(rlac.poor_shares.get(k, 0.0) - rlac.well_shares.get(k, 0.0))} for k in keys]
    rows.sort(key=lambda r: -r["poor_minus_well"])
    table = "\n".join(f"- {r['component']}: well {_g(r['well'])}, poor {_g(r['poor'])}, "
                      f"poor - well {r['poor_minus_well']:+.4g}" for r in rows)
    culprits = [r["component"] for r in rows if r["poor_minus_well"] > 0]
    if rlac.passed:
        verdict = f"PASSED (margin {_g(rlac.margin)}: every well episode out-scores every poor one)."
        diagnosis = "The reward ranks the task outcomes consistently."
    else:
        verdict = (f"FAILED (the lowest well return {_g(rlac.well_min)} does not exceed the highest poor return "
                   f"{_g(rlac.poor_max)}): the reward has a logic error.")
        diagnosis = ("Components that favour the poor episode, largest first: " + ", ".join(culprits) +
                     ". Reduce, redefine or re-sign them, or strengthen the terms that separate good from bad "
                     "task performance." if culprits else
                     "No single component favours the poor episode; the terms are too weak to separate them.")
    s_well = [float(eps[i].meta["S_ep"]) for i in rlac.well]
    s_poor = [float(eps[i].meta["S_ep"]) for i in rlac.poor]
    data = {"name": name, "passed": rlac.passed, "margin": rlac.margin, "components": rows, "culprits": culprits,
            "well_id": w["id"], "poor_id": p["id"]}
    data["text"] = fill("feedback_logic", name=name, verdict=verdict, n_well=len(rlac.well), n_poor=len(rlac.poor),
                        well_threshold=_g(min(s_well)), poor_threshold=_g(max(s_poor)), well_id=w["id"],
                        well_s_ep=_g(float(w["S_ep"])), well_per_ep=_g(float(w["PER_ep"])),
                        well_return=_g(rlac.well_min), poor_id=p["id"], poor_s_ep=_g(float(p["S_ep"])),
                        poor_per_ep=_g(float(p["PER_ep"])), poor_return=_g(rlac.poor_max), component_table=table,
                        diagnosis=diagnosis)
    return data


def execution_feedback(name: str, stage: str, reason: str, line: int | None) -> dict[str, Any]:
    """Why a candidate was not executable."""
    text = fill("feedback_execution", name=name, stage=stage, reason=reason,
                line_text="" if line is None else f" (line {line})")
    return {"name": name, "stage": stage, "reason": reason, "line": line, "text": text}


def eureka_reflection(name: str, evaluations: Sequence[Mapping[str, Any]], max_points: int = 10) -> dict[str, Any]:
    """Eureka's reward reflection: each component's value (mean across agents) along training."""
    if not evaluations:
        raise ValueError("evaluations: reward reflection needs at least one periodic evaluation")
    pts = _sample(list(evaluations), max_points)
    interval = max(1, len(evaluations) // len(pts))
    lines = []
    series: dict[str, list[float]] = {}
    for k in evaluations[-1]["components"]:
        vals = [e["components"][k]["mean"] for e in pts if k in e["components"]]
        series[k] = vals
        lines.append(f"{k}: [{', '.join(_g(v) for v in vals)}], Max: {_g(max(vals))}, "
                     f"Mean: {_g(float(np.mean(vals)))}, Min: {_g(min(vals))}")
    s_line = ", ".join(_g(e["S_ep"]) for e in pts)
    p_line = ", ".join(_g(e["PER_ep"]) for e in pts)
    text = fill("eureka_reward_reflection", name=name, interval=interval, lines="\n".join(lines),
                s_ep_line=f"[{s_line}]", per_line=f"[{p_line}]")
    return {"name": name, "series": series, "S_ep": [e["S_ep"] for e in pts], "PER_ep": [e["PER_ep"] for e in pts],
            "text": text}
