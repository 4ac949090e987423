"""The default trainer of evolution jobs: MADDPG (``lere.marl.train``) then a test evaluation.

Runs inside a worker process (see :mod:`lere.jobs`). The reward is loaded from the
job's code text; during training it is wrapped in :class:`DiagnosticReward`, which adds the per-UAV
state metrics (PER, position error, speed, SE share) to each step's breakdown as *unweighted*
``metric:<name>`` local terms. The rewards the agents learn from are untouched; the trainer's
per-agent statistics (mean and variance across agents, every episode and periodic evaluation) then
cover the local metrics too, which is what macro feedback reports.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from lere.jobs import TrainJob

__all__ = ["DiagnosticReward", "METRICS", "train_candidate", "evaluation_entry", "DEFAULT_TRAINER"]

DEFAULT_TRAINER = "lere.evolution.training:train_candidate"

METRICS: tuple[str, ...] = ("PER", "position_error", "speed", "SE_share")


class DiagnosticReward:
    """``reward`` plus unweighted per-UAV metrics in the breakdown (``metric:<name>``); totals unchanged."""

    def __init__(self, reward: Any) -> None:
        self._reward = reward
        self.name = reward.name
        self.source = reward.source
        self.weights = reward.weights

    def evaluate(self, record: Any) -> Any:
        from lere.rewards.components import local_se_share
        from lere.rewards.hybrid import RewardBreakdown

        b = self._reward.evaluate(record)
        metrics = {"metric:PER": record.per, "metric:position_error": record.position_error,
                   "metric:speed": record.speed, "metric:SE_share": local_se_share(record)}
        return RewardBreakdown(total=b.total, global_terms=b.global_terms,
                               local_terms={**b.local_terms, **metrics}, weights=b.weights)


def evaluation_entry(row: dict[str, Any], weights: Any) -> dict[str, Any]:
    """A periodic-evaluation row of ``lere.marl.train`` in the schema macro feedback reads."""
    components: dict[str, dict[str, float]] = {}
    metrics: dict[str, dict[str, float]] = {}
    for key, value in row.items():
        parts = key.split("/")
        if len(parts) != 3 or parts[0] not in ("global", "local") or parts[2] != "mean":
            continue
        kind, name = parts[0], parts[1]
        stats = {"mean": float(value), "var": float(row.get(f"{kind}/{name}/var", 0.0))}
        if name.startswith("metric:"):
            metrics[name.split(":", 1)[1]] = stats
        else:
            components[f"{kind}:{name}"] = {**stats, "weight": float(weights[kind][name])}
    return {"episode": int(row["episode"]), "S_ep": float(row["S_ep_mean"]), "PER_ep": float(row["PER_ep_mean"]),
            "return": float(row["return_mean"]),
            "agent_return": {"mean": float(row["return_mean"]), "var": float(row.get("return_var", 0.0))},
            "components": components, "local_metrics": metrics}


def train_candidate(job: TrainJob) -> dict[str, Any]:
    """Train MADDPG on the job's reward, evaluate the policy on the test seeds, save the episodes."""
    from lere.marl import evaluate, train
    from lere.rewards.loader import load_reward

    reward = load_reward(job.reward_code, name=job.name)
    out = Path(job.out)
    train_dir = out / "train"
    if train_dir.is_dir() and not (train_dir / "run.json").is_file():
        shutil.rmtree(train_dir)  # killed before the trainer's first run.json: nothing to resume from
    result = train(job.config, DiagnosticReward(reward), motion=job.motion, episodes=job.episodes, seed=job.seed,
                   out=train_dir, resume=(train_dir / "run.json").is_file(), progress=False, threads=1,
                   device=job.device)
    ev = evaluate(result.agent.policy(), job.config.scenario, motion=job.motion, episodes=job.eval_episodes,
                  seed=job.eval_seed, keep_records=True, reward=reward)
    paths = []
    for rec, seed, s_ep, per_ep in zip(ev.records, ev.seeds, ev.S_ep, ev.PER_ep):
        rel = f"eval/seed_{seed}.npz"
        rec.save(out / rel)
        paths.append(rel)
    history = [{"episode": int(h["episode"]), "S_ep": float(h["S_ep"]), "PER_ep": float(h["PER_ep"]),
                "return": float(h["return"])} for h in result.history]
    return {"status": "ok", "S_ep": ev.S_ep_mean, "PER_ep": ev.PER_ep_mean,
            "S_ep_all": [float(x) for x in ev.S_ep], "PER_ep_all": [float(x) for x in ev.PER_ep],
            "returns": [float(x) for x in np.asarray(ev.returns)], "eval_records": paths,
            "evaluations": [evaluation_entry(e, reward.weights) for e in result.evaluations],
            "history": history, "policy_dir": "train", "env_steps": int(result.env_steps)}
