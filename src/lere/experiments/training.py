"""The trainer of the reproduction's jobs: MADDPG under one reward and motion model, then tests on fixed
test seeds under each test condition of the job's ``eval_motions`` (``"im"``, ``"fm"`` or a condition of
:mod:`lere.experiments.conditions`). Runs inside a worker of :mod:`lere.jobs`; a job killed half-way resumes
from its training checkpoint."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lere.io import atomic_write
from lere.jobs import TrainJob
from lere.marl.plots import TRAJECTORY_PANELS

__all__ = ["REPRO_TRAINER", "train_and_test", "trajectory_file"]

REPRO_TRAINER = "lere.experiments.training:train_and_test"


def trajectory_file(i: int) -> str:
    """The file of FM test episode ``i``'s trajectory in a job's folder (the first keeps its earlier name, which
    jobs stored before the others were kept still have)."""
    return "trajectory_fm.npz" if i == 0 else f"trajectory_fm_{i}.npz"


def train_and_test(job: TrainJob) -> dict[str, Any]:
    """Train, test under every condition of ``job.eval_motions`` (per-slot diagnostics of each FM condition
    beside its S_ep and PER_ep), keep the first FM test episodes' trajectories."""
    from lere.experiments.conditions import check_conditions, slot_diagnostics, test_scenario
    from lere.marl import evaluate, train

    check_conditions(job.eval_motions)

    out = Path(job.out)
    train_dir = out / "train"
    resume = (train_dir / "checkpoint.pt").is_file()
    result = train(job.config, job.reward_code, motion=job.motion, episodes=job.episodes, seed=job.seed,
                   out=train_dir, resume=resume, force=not resume, progress=False, threads=1, device=job.device)
    history = [{k: v for k, v in row.items() if isinstance(v, (int, float))} for row in result.history]
    policy = result.agent.policy()
    tests: dict[str, Any] = {}
    for condition in job.eval_motions:
        motion, scenario = test_scenario(job.config.scenario, condition)
        keep = motion == "fm"
        ev = evaluate(policy, scenario, motion=motion, episodes=job.eval_episodes, seed=job.eval_seed,
                      keep_records=keep)
        tests[condition] = {"S_ep": [float(x) for x in ev.S_ep], "PER_ep": [float(x) for x in ev.PER_ep]}
        if keep:
            tests[condition]["slots"] = slot_diagnostics(ev.records)
        if condition == "fm":  # the first FM test episodes feed the trajectory figures (one panel each)
            for i, episode in enumerate(ev.records[:TRAJECTORY_PANELS]):
                arrays = {name: episode.arrays[name] for name in ("q_tgt", "q_act", "q_start", "se_mean")}
                arrays["ue_pos"] = episode.arrays["ue_pos"][0]
                atomic_write(out / trajectory_file(i), lambda fh: np.savez_compressed(fh, **arrays))
    # the learning curve on the periodic evaluations' seeds (never the tests' seeds: ReproContext keeps them apart)
    curve = [{k: row[k] for k in ("episode", "S_ep_mean", "PER_ep_mean")} for row in result.evaluations]
    return {"motion": job.motion, "seed": job.seed, "episodes": job.episodes, "history": history,
            "evaluations": curve, "tests": tests}
