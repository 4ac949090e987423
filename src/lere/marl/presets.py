"""Budgets of ``lere train --preset``: smoke (CI), quick (a quarter hour), standard (the standard reproduction's
main training) and paper; nested ``LereConfig`` overrides like every config preset (:mod:`lere.presets`), the
run's episode count being ``maddpg.episodes``."""

from __future__ import annotations

from typing import Any

from lere.config import PAPER_MADDPG, LereConfig
from lere.presets import apply_overrides, get_preset

__all__ = ["TRAIN_PRESETS", "apply_preset"]

TRAIN_PRESETS: dict[str, dict[str, Any]] = {
    # CI / tests: a few short episodes, small networks, few Monte Carlo draws; reaches the update branch.
    "smoke": {"scenario": {"episode_length": 10, "se_window": 2,
                           "radio": {"realizations": 16, "eval_realizations": 16}},
              "maddpg": {"episodes": 3, "hidden": (64, 64), "buffer_size": 2_000, "batch_size": 16,
                         "warmup_steps": 10, "noise_decay_episodes": 3, "eval_every": 2, "eval_episodes": 1,
                         "checkpoint_every": 1}},
    # a quarter hour on one core with the default (shared) learner: full-length episodes, its defaults.
    "quick": {"maddpg": {"episodes": 400, "noise_decay_episodes": 200, "eval_every": 25, "eval_episodes": 5,
                         "checkpoint_every": 10}},
    # what `lere reproduce --preset standard` trains its main policies with (lere.experiments.presets: 300 episodes
    # of 40 slots, the cheaper learner, exploration decayed over the run); a test holds the two equal.
    "standard": {"scenario": {"episode_length": 40, "radio": {"realizations": 100, "eval_realizations": 500}},
                 "maddpg": {"episodes": 300, "hidden": (128, 128), "update_every": 8, "noise_decay_episodes": 300,
                            "eval_every": 30, "eval_episodes": 5, "checkpoint_every": 10}},
    # the paper's MADDPG (Section VI-B, PAPER_MADDPG: the Table's values) and T = 100; the episode budget
    # and the exploration schedule are ours (not in the paper).
    "paper": {"maddpg": {**PAPER_MADDPG, "episodes": 2_000, "warmup_steps": 2_000, "noise_decay_episodes": 1_000,
                         "eval_every": 50, "eval_episodes": 5, "checkpoint_every": 25}},
}
"""preset name -> {"scenario": {...}, "maddpg": {...}} overrides of a LereConfig"""


def apply_preset(config: LereConfig, preset: str) -> LereConfig:
    """``config`` with a preset's overrides (its episode count in ``maddpg.episodes``)."""
    return apply_overrides(config, get_preset(TRAIN_PRESETS, preset))
