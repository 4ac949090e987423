"""Training jobs of the reproduction: keyed, cached, resumable and run in parallel processes.

A :class:`TrainJob` trains one MADDPG policy under one reward and motion model, then tests it on
fixed test seeds under each requested motion model. Its result lands in
``<root>/<key>/result.json`` (written atomically, last); a job whose result exists is
not run again, and a job killed half-way resumes from its training checkpoint. Identical jobs
requested by several experiments (e.g. LERE-FM at N=6 for the convergence curves, the antenna
sweep and the cross-evaluation table) run once.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lere.config import LereConfig, config_to_dict
from lere.io import atomic_write, atomic_write_json

__all__ = ["TrainJob", "run_jobs", "load_result"]


@dataclass(frozen=True)
class TrainJob:
    """Train under ``motion`` with the reward code ``reward_source``, then test under ``eval_motions``."""

    label: str
    reward_source: str
    motion: str
    config: LereConfig
    episodes: int
    seed: int
    eval_motions: tuple[str, ...] = ("im", "fm")
    eval_episodes: int = 5
    eval_seed: int = 10_000

    @property
    def key(self) -> str:
        """Content hash: the same job (config, reward, budget, seeds) gives the same key."""
        payload = json.dumps({
            "reward": self.reward_source, "motion": self.motion, "config": config_to_dict(self.config),
            "episodes": self.episodes, "seed": self.seed, "eval_motions": list(self.eval_motions),
            "eval_episodes": self.eval_episodes, "eval_seed": self.eval_seed
        }, sort_keys=True)
        return hashlib.sha256(payload.encode("utf-8")).hexdigest()[:12]

    def directory(self, root: Path) -> Path:
        # Keyed by content only: experiments that label the same job differently share it.
        return Path(root) / self.key


def load_result(job: TrainJob, root: Path) -> dict[str, Any] | None:
    """The stored result of ``job``, or None if it has not finished."""
    path = job.directory(root) / "result.json"
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))


def _run_one(job: TrainJob, run_dir: str) -> dict[str, Any]:
    """Worker body (a fresh spawned process): train, test, write result.json, return it."""
    import torch

    from lere.marl import evaluate, train

    torch.set_num_threads(1)
    run_dir_path = Path(run_dir)
    train_dir = run_dir_path / "train"
    resume = (train_dir / "checkpoint.pt").is_file()
    result = train(job.config, job.reward_source, motion=job.motion, episodes=job.episodes, seed=job.seed,
                   out=train_dir, resume=resume, force=not resume, progress=False)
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
            atomic_write(run_dir_path / "trajectory_fm.npz", lambda fh: np.savez_compressed(fh, **arrays))
    out = {"label": job.label, "key": job.key, "motion": job.motion, "seed": job.seed, "episodes": job.episodes,
           "history": history, "tests": tests}
    atomic_write_json(run_dir_path / "result.json", out)
    return out


def run_jobs(jobs: Sequence[TrainJob], root: Path, workers: int = 2, progress: bool = True) -> dict[str, dict]:
    """Run every job not finished yet (``workers`` processes) and return all results by key."""
    from tqdm import tqdm

    root = Path(root)
    unique = {job.key: job for job in jobs}
    results: dict[str, dict] = {}
    todo = []
    for key, job in unique.items():
        done = load_result(job, root)
        if done is None:
            todo.append(job)
        else:
            results[key] = done
    if not todo:
        return results
    bar = tqdm(total=len(todo), desc="training jobs", unit="job", disable=not progress)
    if workers <= 1 or len(todo) == 1:
        for job in todo:
            bar.set_postfix_str(job.label)
            results[job.key] = _run_one(job, str(job.directory(root)))
            bar.update()
    else:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(_run_one, job, str(job.directory(root))): job for job in todo}
            for future in as_completed(futures):
                job = futures[future]
                results[job.key] = future.result()
                bar.set_postfix_str(job.label)
                bar.update()
    bar.close()
    return results
