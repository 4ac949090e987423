"""Relabelled group training as a job: the candidates of one round train on one stream of transitions.

The training is ``lere.marl.train(reward, relabel=others)`` (the one training loop; its docstring says how the
episodes rotate over the learners and what that costs); this module runs it as a job of :mod:`lere.jobs` and
tests each member like an independent candidate. It is *not* the paper's protocol (independent training per
reward, ``EvolutionConfig.relabel = False``, the default); :func:`measure` compares the two. Seeding is
``lere.marl.train``'s, so a group of one reproduces independent training exactly (a test checks this).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lere.io import atomic_write
from lere.jobs import TrainJob

__all__ = ["train_group", "measure", "GROUP_TRAINER"]

GROUP_TRAINER = "lere.evolution.relabel:train_group"


def train_group(job: TrainJob) -> dict[str, Any]:
    """Train every member of ``job.members`` on shared, relabelled transitions; per member, the outcome of an
    independent candidate (the schema of :mod:`lere.marl.job`) with its policy in ``policy.pt``."""
    import torch

    from lere.marl import train
    from lere.marl.job import conditions_of, evaluate_conditions, training_summary
    from lere.rewards import reward_from_code

    if not job.members:
        raise ValueError("job.members: a group job needs at least one member")
    conditions_of(job)
    rewards = [reward_from_code(code, name=name) for name, code, _ in job.members]
    first = train(job.config, rewards[0], motion=job.motion, episodes=job.episodes, seed=job.seed, progress=False,
                  threads=1, device=job.device, relabel=rewards[1:])
    members = []
    for (name, _, out), reward, result in zip(job.members, rewards, [first, *first.relabelled]):
        out_dir = Path(out)
        tested = evaluate_conditions(result.agent.policy(), reward, job, out_dir)
        state = result.agent.state_dict()
        atomic_write(out_dir / "policy.pt", lambda fh, s=state: torch.save(s, fh))
        members.append({"name": name, "status": "ok", **tested,
                        **training_summary(job, result.history, result.evaluations, result.env_steps),
                        "policy_dir": ".", "policy_file": "policy.pt", "shared_with": [m[0] for m in job.members]})
    return {"status": "ok", "members": members, "env_steps": first.env_steps}


def measure(config: Any, codes: Sequence[str], out: str | Path, seed: int = 0) -> dict[str, Any]:
    """Wall time and results of K independent trainings against one shared, relabelled group (in-process).

    Both sides use the same trainer code path (:func:`train_group`), independently one candidate per
    group and jointly all K in one group, so the ratio isolates what sharing the rollouts saves.
    """
    from lere.jobs import run_job

    out = Path(out)
    evo = config.evolution
    names = [f"c{k}" for k in range(len(codes))]

    def group(tag: str, idx: Sequence[int]) -> TrainJob:
        return TrainJob(name=f"{tag}-group", reward_code="", config=config, seed=seed, out=str(out / tag),
                        episodes=evo.train_episodes, eval_episodes=evo.eval_episodes,
                        eval_seed=config.maddpg.eval_seed, motion=evo.motion, trainer=GROUP_TRAINER,
                        members=tuple((names[k], codes[k], str(out / tag / names[k])) for k in idx))

    t0 = time.perf_counter()
    independent = [run_job(group(f"independent-{k}", [k])) for k in range(len(codes))]
    t_ind = time.perf_counter() - t0
    t0 = time.perf_counter()
    shared = run_job(group("shared", range(len(codes))))
    t_sh = time.perf_counter() - t0
    return {"candidates": len(codes), "independent_s": t_ind, "shared_s": t_sh, "speedup": t_ind / t_sh,
            "independent_env_steps": sum(r["env_steps"] for r in independent), "shared_env_steps": shared["env_steps"],
            "independent": [{"S_ep": r["members"][0]["S_ep"], "PER_ep": r["members"][0]["PER_ep"]} for r in independent],
            "shared": [{"S_ep": m["S_ep"], "PER_ep": m["PER_ep"]} for m in shared["members"]]}
