"""Train, then test: the job of ``lere evolve`` and ``lere reproduce`` (run by :mod:`lere.jobs` in a worker).

:func:`train_and_test` trains MADDPG (:func:`lere.marl.train`) on the job's reward code under its motion model,
then tests the policy on the job's test seeds under every condition of ``job.eval_motions``
(:mod:`lere.marl.conditions`; none given: the training motion alone). The training motion's test is the job's
headline. A job killed half-way resumes from its training checkpoint. One result schema (JSON, written to
``result.json`` by :mod:`lere.jobs`) for every caller:

==================  ===========================================================================================
key                 value
==================  ===========================================================================================
``S_ep``            mean S_ep of the headline test (under ``motion``) [bit/s/Hz]
``PER_ep``          mean PER_ep of the headline test
``tests``           condition -> ``S_ep``, ``PER_ep`` and ``returns`` (under the job's reward) per test episode;
                    every FM condition adds ``slots`` (:func:`~lere.marl.conditions.slot_diagnostics`)
``eval_records``    the headline test's episodes, saved as ``eval/seed_N.npz`` (:class:`lere.record.EpisodeRecord`,
                    reward terms in their meta; micro feedback reads them)
``history``         one row per training episode: the scalar fields of ``TrainResult.history``
``evaluations``     the periodic evaluations on the curve seeds (``TrainResult.evaluations``: metric summaries and
                    reward terms; non-finite values as null)
``motion``,         the training motion, seed and episodes
``seed``,
``episodes``
``env_steps``       environment steps of the training
``updates``         gradient updates of the training (0: the policy is its initialisation)
``policy_dir``      where the trained run is, relative to the job's folder (``lere.marl.load_run`` reads it)
==================  ===========================================================================================

Under the condition ``"fm"`` the first :data:`~lere.marl.plots.TRAJECTORY_PANELS` test episodes' trajectories
are also kept (:func:`trajectory_file`) for the trajectory figures.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lere.io import atomic_write
from lere.jobs import TrainJob
from lere.marl.rundir import json_safe

__all__ = ["TRAINER", "train_and_test", "evaluate_conditions", "training_summary", "conditions_of", "trajectory_file"]

TRAINER = "lere.marl.job:train_and_test"
"""the ``TrainJob.trainer`` path of :func:`train_and_test`"""


def trajectory_file(i: int) -> str:
    """The file of FM test episode ``i``'s trajectory in a job's folder."""
    return f"trajectory_fm_{i}.npz"


def conditions_of(job: TrainJob) -> tuple[str, ...]:
    """The conditions ``job`` is tested under; raises unless they are known and include the training motion."""
    from lere.marl.conditions import check_conditions

    conditions = tuple(job.eval_motions) or (job.motion,)
    check_conditions(conditions)
    if job.motion not in conditions:
        raise ValueError(f"eval_motions {list(conditions)} must include the training motion {job.motion!r} "
                         "(its test is the job's headline)")
    return conditions


def evaluate_conditions(policy: Any, reward: Any, job: TrainJob, out: Path) -> dict[str, Any]:
    """Test ``policy`` under every condition of ``job`` (the ``S_ep``, ``PER_ep``, ``tests`` and ``eval_records``
    of the schema above); the headline test's episodes and the FM trajectories are saved under ``out``."""
    from lere.marl.conditions import slot_diagnostics, condition_scenario
    from lere.marl.evaluation import evaluate
    from lere.marl.plots import TRAJECTORY_PANELS

    tests: dict[str, Any] = {}
    eval_records: list[str] = []
    for condition in conditions_of(job):
        motion, scenario = condition_scenario(job.config.scenario, condition)
        headline = condition == job.motion
        keep = headline or motion == "fm"
        ev = evaluate(policy, scenario, motion=motion, episodes=job.eval_episodes, seed=job.eval_seed,
                      keep_records=keep, reward=reward)
        tests[condition] = {"S_ep": [float(x) for x in ev.S_ep], "PER_ep": [float(x) for x in ev.PER_ep],
                            "returns": [float(x) for x in ev.returns]}
        if motion == "fm":
            tests[condition]["slots"] = slot_diagnostics(ev.records)
        if headline:
            for record, seed in zip(ev.records, ev.seeds):
                eval_records.append(f"eval/seed_{seed}.npz")
                record.save(out / eval_records[-1])
        if condition == "fm":
            for i, episode in enumerate(ev.records[:TRAJECTORY_PANELS]):
                arrays = {name: episode.arrays[name] for name in ("q_tgt", "q_act", "q_start", "se_mean")}
                arrays["ue_pos"] = episode.arrays["ue_pos"][0]
                atomic_write(out / trajectory_file(i), lambda fh, a=arrays: np.savez_compressed(fh, **a))
    headline = tests[job.motion]
    return {"S_ep": float(np.mean(headline["S_ep"])), "PER_ep": float(np.mean(headline["PER_ep"])), "tests": tests,
            "eval_records": eval_records}


def training_summary(job: TrainJob, history: Sequence[dict[str, Any]], evaluations: Sequence[dict[str, Any]],
                     env_steps: int) -> dict[str, Any]:
    """The schema's training part (``history``, ``evaluations``, ``motion``, ``seed``, ``episodes``, ``env_steps``,
    ``updates``) of a training under ``job``."""
    scalars = [{k: v for k, v in row.items() if isinstance(v, (int, float, str))} for row in history]
    return {"motion": job.motion, "seed": job.seed, "episodes": job.episodes, "history": json_safe(scalars),
            "evaluations": json_safe(list(evaluations)), "env_steps": int(env_steps),
            "updates": int(history[-1].get("updates", 0)) if history else 0}


def train_and_test(job: TrainJob) -> dict[str, Any]:
    """Train on ``job.reward_code`` under ``job.motion``, then test (:func:`evaluate_conditions`); the schema above."""
    from lere.marl.trainer import train
    from lere.rewards import reward_from_code

    conditions_of(job)  # a bad condition fails before the training, not after it
    reward = reward_from_code(job.reward_code, name=job.name)
    out = Path(job.out)
    train_dir = out / "train"
    resume = (train_dir / "checkpoint.pt").is_file()
    result = train(job.config, reward, motion=job.motion, episodes=job.episodes, seed=job.seed, out=train_dir,
                   resume=resume, force=not resume, progress=False, threads=1, device=job.device)
    return {"status": "ok", **evaluate_conditions(result.agent.policy(), reward, job, out),
            **training_summary(job, result.history, result.evaluations, result.env_steps), "policy_dir": "train"}
