"""What every experiment of the reproduction shares: its output record and the run context."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lere.config import LereConfig, flat_config_dict
from lere.experiments.presets import ReproducePreset
from lere.io import atomic_write_json
from lere.jobs import TrainJob, run_jobs
from lere.marl.job import TRAINER
from lere.presets import apply_overrides

__all__ = ["Table", "ExperimentOutput", "ReproContext", "METHOD_REWARDS", "s_ep_sample", "budget_of",
           "baseline_budget"]

# The paper's three reward designs and the built-in reward each one trains with (Section VIII-B): the rewards the
# paper published, transcribed, hence "-paper" (the rewards our own loops evolve are "LERE-ours" / "EUREKA-ours").
METHOD_REWARDS: dict[str, str] = {"Human": "human", "EUREKA-paper": "eureka", "LERE-paper": "lere_opt"}
CURVE_POINTS = 10
"""periodic evaluations per training job: its learning curve, which the claims read for convergence"""
CURVE_SEED = 50_000
"""first seed of the periodic evaluations, apart from the test seeds (10_000 + the reproduction's seed, ...)"""
# MaddpgConfig fields that place or log a training but do not change what it learns
_UNLEARNED = ("eval_every", "eval_episodes", "eval_seed", "checkpoint_every", "save_buffer", "episodes")


def budget_of(jobs: Sequence[TrainJob]) -> dict[str, Any]:
    """What the policies of one claims sample were trained with: the learner and a digest of its configuration,
    episodes, slots per episode, training and test realizations, and the training seeds. Two samples are
    compared only when these match (:mod:`lere.experiments.claims`)."""
    import hashlib
    import json

    budgets = []
    for job in jobs:
        learner = {k: v for k, v in flat_config_dict(job.config)["maddpg"].items() if k not in _UNLEARNED}
        sc = job.config.scenario
        budgets.append({"trained": True, "learner": job.config.maddpg.learner,
                        "learner_config": hashlib.sha256(json.dumps(learner, sort_keys=True).encode()).hexdigest()[:8],
                        "episodes": job.episodes, "episode_length": sc.episode_length,
                        "realizations": sc.radio.realizations, "eval_realizations": sc.radio.eval_realizations})
        if budgets[-1] != budgets[0]:
            raise ValueError(f"jobs of one sample must share their budget: {job.name} differs from {jobs[0].name}")
    return {**budgets[0], "training_seeds": [int(j.seed) for j in jobs]}


def baseline_budget(scenario: Any) -> dict[str, Any]:
    """The budget record of an untrained baseline tested on ``scenario``'s evaluation realizations."""
    return {"trained": False, "eval_realizations": scenario.radio.eval_realizations}


def s_ep_sample(jobs: Sequence[TrainJob], results: dict[str, dict], motion: str) -> dict[str, Any]:
    """The ``samples`` entry of training jobs (training seeds of one variant, same test seeds) tested under
    ``motion``: S_ep per training seed and test seed, the budget, and each run's learning curve (test S_ep at
    its periodic evaluations); ``results`` maps job keys to their results."""
    first = jobs[0]
    if any((j.eval_seed, j.eval_episodes) != (first.eval_seed, first.eval_episodes) for j in jobs):
        raise ValueError("jobs of one sample must share their test seeds (eval_seed, eval_episodes)")
    curves = [[row["S_ep_mean"] for row in results[j.key].get("evaluations", [])] for j in jobs]
    return {"test_seeds": list(range(first.eval_seed, first.eval_seed + first.eval_episodes)),
            "S_ep": [list(results[j.key]["tests"][motion]["S_ep"]) for j in jobs], "budget": budget_of(jobs),
            "curves": curves if all(curves) else None}


@dataclass
class Table:
    """A table of the report; ``paper`` columns hold the paper's values beside ours."""

    name: str
    caption: str
    columns: list[str]
    rows: list[list[Any]]

    def finite_cells(self) -> bool:
        """Every numeric cell is finite (text and explicit '--' cells are allowed)."""
        return all(not isinstance(v, float) or math.isfinite(v) for row in self.rows for v in row)


@dataclass
class ExperimentOutput:
    """One experiment's tables, figures (caption, path relative to the output folder) and notes.

    ``samples`` keeps the per-layout values the claims table (:mod:`lere.experiments.claims`) needs:
    ``"POLICY:MOTION"`` -> ``{"test_seeds": [...], "S_ep": [[...] per training seed]}``, one S_ep per test
    seed, so that two policies tested on the same seeds give paired differences.
    """

    key: str
    title: str
    tables: list[Table] = field(default_factory=list)
    figures: list[tuple[str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    wall_time_s: float = 0.0
    samples: dict[str, dict[str, Any]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> ExperimentOutput:
        # outputs stored before ``samples`` existed load without them (their claims read "not measured")
        out = cls(key=data["key"], title=data["title"], notes=list(data["notes"]),
                  wall_time_s=float(data["wall_time_s"]), samples=dict(data.get("samples", {})))
        out.tables = [Table(**t) for t in data["tables"]]
        out.figures = [tuple(f) for f in data["figures"]]
        return out

    def save(self, path: Path) -> None:
        atomic_write_json(path, self.to_json())

    @classmethod
    def load(cls, path: Path) -> ExperimentOutput:
        return cls.from_json(json.loads(Path(path).read_text(encoding="utf-8")))


@dataclass
class ReproContext:
    """The preset, the base configuration and the output folder shared by all experiments; ``backend`` and
    ``address`` say where training jobs run (:mod:`lere.jobs`), which no result depends on."""

    preset: ReproducePreset
    base: LereConfig
    out: Path
    seed: int = 0
    progress: bool = True
    backend: str = "local"
    address: str = ""

    @property
    def jobs_root(self) -> Path:
        return self.out / "runs"

    @property
    def figures_dir(self) -> Path:
        return self.out / "figures"

    def config(self, n_antennas: int | None = None, n_uavs: int | None = None, n_ues: int | None = None,
               episodes: int | None = None) -> LereConfig:
        """The base configuration scaled to this preset (episode length, realizations, exploration)."""
        sc = self.base.scenario
        radio = dataclasses.replace(
            sc.radio, realizations=self.preset.realizations, eval_realizations=self.preset.eval_realizations,
            n_antennas=sc.radio.n_antennas if n_antennas is None else n_antennas)
        scenario = dataclasses.replace(
            sc, radio=radio, episode_length=self.preset.episode_length,
            se_window=min(sc.se_window, self.preset.episode_length),
            n_uavs=sc.n_uavs if n_uavs is None else n_uavs, n_ues=sc.n_ues if n_ues is None else n_ues)
        episodes = self.preset.episodes if episodes is None else episodes
        total_steps = episodes * scenario.episode_length
        m = apply_overrides(self.base, {"maddpg": self.preset.maddpg}).maddpg
        # Short budgets: start learning after a fifth of the steps and decay exploration over the run.
        # The learning curve: CURVE_POINTS periodic evaluations on seeds apart from the tests' (10_000 + seed ..).
        maddpg = dataclasses.replace(
            m, warmup_steps=min(m.warmup_steps, max(m.batch_size, total_steps // 5)),
            noise_decay_episodes=min(m.noise_decay_episodes, max(1, episodes)),
            eval_every=max(1, episodes // CURVE_POINTS), eval_episodes=min(m.eval_episodes, self.preset.eval_episodes),
            eval_seed=CURVE_SEED, checkpoint_every=min(m.checkpoint_every, max(1, episodes)))
        return dataclasses.replace(self.base, scenario=scenario, maddpg=maddpg)

    def job(self, label: str, reward_source: str, motion: str, seed: int, config: LereConfig | None = None,
            episodes: int | None = None, eval_motions: Sequence[str] | None = None) -> TrainJob:
        """A training job at this preset's budget; tested under both motions when IM-trained (the matched and the
        mismatched test), under FM when FM-trained (the only test the experiments read)."""
        if eval_motions is None:
            eval_motions = ("im", "fm") if motion == "im" else ("fm",)
        job = TrainJob(name=label, trainer=TRAINER, reward_code=reward_source,
                       config=config if config is not None else self.config(), seed=seed,
                       episodes=self.preset.episodes if episodes is None else episodes,
                       eval_episodes=self.preset.eval_episodes, eval_seed=10_000 + self.seed, out="", motion=motion,
                       eval_motions=tuple(eval_motions))
        # Foldered by content only: experiments that label the same job differently share it.
        return dataclasses.replace(job, out=str(self.jobs_root / job.key))

    def run_jobs(self, jobs: Sequence[TrainJob]) -> dict[str, dict]:
        """Every job's result by key; unfinished jobs run on the context's backend, failed ones again."""
        from lere.progress import progress_bar

        # shown once the number of jobs to run is known (a delay > 0 keeps the bar from drawing before that)
        with progress_bar(total=0, desc="training jobs", unit="job", disable=not self.progress, delay=1e-3) as bar:
            def planned(todo: int) -> None:
                bar.total = todo
                if todo:  # all stored: nothing to show
                    bar.refresh()

            def done(job: TrainJob, result: Any) -> None:
                bar.set_postfix_str(f"last: {job.name}", refresh=False)
                bar.update()

            results = run_jobs(jobs, self.backend, self.preset.workers, address=self.address, on_done=done,
                               retry_failed=True, on_todo=planned)
        failed = {job.key: (job, r) for job, r in zip(jobs, results) if r["status"] != "ok"}
        if failed:
            lines = [f"{job.name} ({job.out}): {r['status']}: {str(r.get('error', '')).strip()}"
                     for job, r in failed.values()]
            raise RuntimeError(f"{len(failed)} training job(s) failed; a rerun retries them:\n" + "\n".join(lines))
        return {job.key: r for job, r in zip(jobs, results)}
