"""Budgets of ``lere evolve --preset``: smoke (minutes on 2 cores), quick (a laptop), standard (the standard
reproduction's evolution runs) and paper.

A preset overrides the scenario's episode length and Monte Carlo realizations, the MADDPG schedule
and the evolution budget; physics and radio constants stay at their defaults. ``paper`` is the
paper's loop (I = 3, C = 3; EUREKA 5 x 16, T = 100) with the paper's MADDPG (``PAPER_MADDPG``) and our
training budget per candidate; smoke and quick train with the default (shared) learner.
"""

from __future__ import annotations

from typing import Any

from lere.config import PAPER_MADDPG, LereConfig
from lere.presets import apply_overrides, get_preset

__all__ = ["EVOLVE_PRESETS", "apply_evolve_preset"]

EVOLVE_PRESETS: dict[str, dict[str, Any]] = {
    "smoke": {
        "scenario": {"episode_length": 8, "se_window": 2, "radio": {"realizations": 16, "eval_realizations": 16}},
        "maddpg": {"hidden": [64, 64], "buffer_size": 2_000, "batch_size": 16, "warmup_steps": 8,
                   "noise_decay_episodes": 2, "eval_every": 1, "eval_episodes": 1, "checkpoint_every": 1},
        "evolution": {"iterations": 1, "candidates": 2, "eureka_iterations": 1, "eureka_candidates": 2,
                      "train_episodes": 2, "eval_episodes": 1, "rlac_episodes_per_policy": 1, "micro_samples": 4,
                      "job_timeout": 900.0},
    },
    "quick": {
        "scenario": {"episode_length": 40, "se_window": 5, "radio": {"realizations": 64, "eval_realizations": 200}},
        "maddpg": {"warmup_steps": 400, "noise_decay_episodes": 20, "eval_every": 5, "eval_episodes": 2,
                   "checkpoint_every": 5},
        "evolution": {"iterations": 3, "candidates": 3, "eureka_iterations": 2, "eureka_candidates": 4,
                      "train_episodes": 30, "eval_episodes": 3, "rlac_episodes_per_policy": 2},
    },
    # what `lere reproduce --preset standard` evolves with (lere.experiments.presets: 2 rounds x 2 candidates, 100
    # training episodes of 40 slots each, the cheaper learner, 20 test episodes); a test holds the two equal.
    "standard": {
        "scenario": {"episode_length": 40, "radio": {"realizations": 100, "eval_realizations": 500}},
        "maddpg": {"hidden": [128, 128], "update_every": 8, "warmup_steps": 800, "noise_decay_episodes": 100,
                   "eval_every": 10, "eval_episodes": 5, "checkpoint_every": 10},
        "evolution": {"iterations": 2, "candidates": 2, "eureka_iterations": 2, "eureka_candidates": 2,
                      "train_episodes": 100, "eval_episodes": 20},
    },
    "paper": {
        "maddpg": {**PAPER_MADDPG, "warmup_steps": 2_000, "noise_decay_episodes": 1_000, "eval_every": 50,
                   "eval_episodes": 5, "checkpoint_every": 25},
        "evolution": {"iterations": 3, "candidates": 3, "eureka_iterations": 5, "eureka_candidates": 16,
                      "train_episodes": 1_500, "eval_episodes": 20, "rlac_episodes_per_policy": 4},
    },
}


def apply_evolve_preset(config: LereConfig, preset: str) -> LereConfig:
    """``config`` with the preset's overrides (:mod:`lere.presets`)."""
    return apply_overrides(config, get_preset(EVOLVE_PRESETS, preset))
