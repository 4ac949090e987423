"""Budgets of ``lere train --preset``: smoke (CI), quick (a quarter hour) and paper; applied with the one preset
mechanism of :mod:`lere.presets`."""

from __future__ import annotations

from typing import Any

from lere.config import PAPER_MADDPG, LereConfig
from lere.presets import apply_overrides, get_preset

__all__ = ["TRAIN_PRESETS", "apply_preset"]

TRAIN_PRESETS: dict[str, dict[str, Any]] = {
    # CI / tests: a few short episodes, small networks, few Monte Carlo draws; reaches the update branch.
    "smoke": {"episodes": 3,
              "scenario": {"episode_length": 10, "se_window": 2,
                           "radio": {"realizations": 16, "eval_realizations": 16}},
              "maddpg": {"hidden": (64, 64), "buffer_size": 2_000, "batch_size": 16, "warmup_steps": 10,
                         "noise_decay_episodes": 3, "eval_every": 2, "eval_episodes": 1, "checkpoint_every": 1}},
    # a quarter hour on one core with the default (shared) learner: full-length episodes, its defaults.
    "quick": {"episodes": 400,
              "maddpg": {"noise_decay_episodes": 200, "eval_every": 25, "eval_episodes": 5, "checkpoint_every": 10}},
    # the paper's MADDPG (Section VI-B, PAPER_MADDPG: the Table's values) and T = 100; the episode budget
    # and the exploration schedule are ours (not in the paper).
    "paper": {"episodes": 2_000,
              "maddpg": {**PAPER_MADDPG, "warmup_steps": 2_000, "noise_decay_episodes": 1_000, "eval_every": 50,
                         "eval_episodes": 5, "checkpoint_every": 25}},
}
"""preset name -> {"episodes": n, "scenario": {...}, "maddpg": {...}} overrides of a LereConfig"""


def apply_preset(config: LereConfig, preset: str) -> tuple[LereConfig, int]:
    """``config`` with a preset's overrides, and the preset's episode count."""
    table = get_preset(TRAIN_PRESETS, preset)
    return apply_overrides(config, {k: v for k, v in table.items() if k != "episodes"}), int(table["episodes"])
