"""The trainer of the reproduction's jobs: MADDPG under one reward and motion model, then tests on fixed
test seeds under each of the job's ``eval_motions``. Runs inside a worker of :mod:`lere.jobs`; a job
killed half-way resumes from its training checkpoint."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lere.io import atomic_write
from lere.jobs import TrainJob

__all__ = ["REPRO_TRAINER", "train_and_test"]

REPRO_TRAINER = "lere.experiments.training:train_and_test"


def train_and_test(job: TrainJob) -> dict[str, Any]:
    """Train, test under every motion of ``job.eval_motions``, keep the first FM test episode's trajectory."""
    from lere.marl import evaluate, train

    out = Path(job.out)
    train_dir = out / "train"
    resume = (train_dir / "checkpoint.pt").is_file()
    result = train(job.config, job.reward_code, motion=job.motion, episodes=job.episodes, seed=job.seed,
                   out=train_dir, resume=resume, force=not resume, progress=False, threads=1, device=job.device)
    history = [{k: v for k, v in row.items() if isinstance(v, (int, float))} for row in result.history]
    policy = result.agent.policy()
    tests: dict[str, Any] = {}
    for motion in job.eval_motions:
        keep = motion == "fm"  # the first FM test episode feeds the trajectory figures
        ev = evaluate(policy, job.config.scenario, motion=motion, episodes=job.eval_episodes, seed=job.eval_seed,
                      keep_records=keep)
        tests[motion] = {"S_ep": [float(x) for x in ev.S_ep], "PER_ep": [float(x) for x in ev.PER_ep]}
        if keep:
            episode = ev.records[0]
            arrays = {name: episode.arrays[name] for name in ("q_tgt", "q_act", "q_start", "se_mean")}
            arrays["ue_pos"] = episode.arrays["ue_pos"][0]
            atomic_write(out / "trajectory_fm.npz", lambda fh: np.savez_compressed(fh, **arrays))
    return {"motion": job.motion, "seed": job.seed, "episodes": job.episodes, "history": history, "tests": tests}
