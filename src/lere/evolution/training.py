"""The default trainer of evolution jobs: MADDPG (``lere.marl.train``) then a test evaluation.

Runs inside a worker process (see :mod:`lere.jobs`). The reward is loaded from the job's code text.
The trainer's periodic evaluations carry, per reward component and per UAV state metric (PER, position
error, speed, SE share; :data:`lere.rewards.terms.STATE_METRICS`), the mean and variance across agents
(:class:`lere.rewards.terms.TermStatistics`); :func:`evaluation_entry` turns one into what macro feedback reads.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from lere.jobs import TrainJob

__all__ = ["train_candidate", "evaluation_entry", "DEFAULT_TRAINER"]

DEFAULT_TRAINER = "lere.evolution.training:train_candidate"


def evaluation_entry(row: dict[str, Any], weights: Any) -> dict[str, Any]:
    """A periodic-evaluation row of ``lere.marl.train`` (its metrics and :class:`TermStatistics`) in the
    schema macro feedback reads."""
    from lere.evolution.feedback import feedback_entry
    from lere.rewards.terms import TermStatistics

    return feedback_entry(TermStatistics.from_row({**row, "return": row["return_mean"]}), weights,
                          episode=int(row["episode"]), s_ep=float(row["S_ep_mean"]), per_ep=float(row["PER_ep_mean"]))


def train_candidate(job: TrainJob) -> dict[str, Any]:
    """Train MADDPG on the job's reward, evaluate the policy on the test seeds, save the episodes."""
    from lere.marl import evaluate, train
    from lere.rewards import reward_from_code

    reward = reward_from_code(job.reward_code, name=job.name)
    out = Path(job.out)
    train_dir = out / "train"
    if train_dir.is_dir() and not (train_dir / "run.json").is_file():
        shutil.rmtree(train_dir)  # killed before the trainer's first run.json: nothing to resume from
    result = train(job.config, reward, motion=job.motion, episodes=job.episodes, seed=job.seed,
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
            "history": history, "policy_dir": "train", "env_steps": int(result.env_steps),
            "updates": int(result.history[-1].get("updates", 0)) if result.history else 0}
