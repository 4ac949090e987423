"""Budgets of ``lere reproduce``: smoke (CI), quick (a laptop, minutes), standard (every claim tested on 3 layouts,
3 training seeds and 20 test episodes at a budget where the policies level off, ~4 h on 2 cores) and paper (full
scale).

A preset only scales budgets (episodes, seeds, antenna sweep, evolution rounds); the physics and
the radio model are the defaults of :mod:`lere.config` in every preset except where a field below
says otherwise (shorter episodes and fewer Monte Carlo realizations in smoke/quick, reported as such).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from lere.config import PAPER_MADDPG
from lere.presets import get_preset as lookup

__all__ = ["ImfmBudget", "ReproducePreset", "PRESETS", "get_preset"]


@dataclass(frozen=True)
class ImfmBudget:
    """Budgets of the IM -> FM study (:mod:`lere.experiments.imfm`), one per preset."""

    episodes_paper: int
    """training episodes of the paper's learner"""
    episodes_default: int
    """training episodes of the default learner"""
    episode_length: int
    """T: slots per episode (the paper: 100)"""
    realizations: int
    """Monte Carlo channel realizations per slot in training"""
    eval_realizations: int
    """Monte Carlo channel realizations per slot in tests"""
    eval_episodes: int
    """test episodes (fixed test seeds) per test condition"""
    layouts: tuple[int, ...]
    """the fixed user layouts of part 1; the sensitivity study runs on the first"""
    seeds: tuple[int, ...]
    """training seeds of every variant"""
    long_factor: int | None = 3
    """the longer IM training of the sensitivity study, in multiples of the learner's episodes (None: left out)"""
    learners: tuple[str, ...] = ("paper", "default")
    """the learners of part 1 (:data:`lere.experiments.imfm.LEARNER_SETTINGS`); training choices of other learners are
    left out. The paper's learner is required: the sensitivity study runs on it"""
    training_choices: tuple[str, ...] | None = None
    """the values of the training choices to train (:data:`lere.experiments.imfm.TRAINING_CHOICES`, e.g.
    "absolute target in Q"); None: all of them"""

    def __post_init__(self) -> None:
        if "paper" not in self.learners:
            raise ValueError(f"ImfmBudget.learners must include 'paper' (the sensitivity study's learner), "
                             f"got {list(self.learners)}")


@dataclass(frozen=True)
class ReproducePreset:
    """One budget for the whole reproduction."""

    name: str
    episodes: int
    """MADDPG training episodes per run"""
    episode_length: int
    """T: slots per episode (the paper: 100)"""
    realizations: int
    """Monte Carlo channel realizations per slot in training"""
    eval_realizations: int
    """Monte Carlo channel realizations per slot in tests"""
    seeds: tuple[int, ...]
    """training seeds of the convergence study (mean and spread over these)"""
    eval_episodes: int
    """test episodes (fixed test seeds) per evaluation"""
    antennas: tuple[int, ...]
    """N values of the matched / mismatched test sweep (Figs. test-1, test-2)"""
    scales: tuple[tuple[int, int], ...]
    """(M, K) settings of the transferability study (N = 6)"""
    flight_preset: str
    """preset of the flight-error study"""
    lere_iterations: int
    lere_candidates: int
    eureka_iterations: int
    eureka_candidates: int
    evolution_episodes: int
    """training episodes per evolution candidate"""
    oracle_layouts: int
    """test layouts of the black-box oracle"""
    oracle_generations: int
    """differential-evolution generations of the oracle's FM-scored position search"""
    oracle_static_generations: int
    """differential-evolution generations of the oracle's static stage (SE at the targets, no flight),
    whose winner seeds the FM-scored search"""
    workers: int
    """parallel training jobs"""
    layout_seeds: tuple[int, ...] = (0,)
    """the fixed user layouts of the paper's reading (``ScenarioConfig.layout_seed``): every experiment but the
    flight study runs once per layout, and the report pools them (docs/design.md "Reproduction")"""
    maddpg: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    """MaddpgConfig overrides of this budget, nested like a config file (a learner's own fields in its section);
    the paper's values stay where it overrides none"""
    imfm: ImfmBudget = ImfmBudget(episodes_paper=2, episodes_default=2, episode_length=6, realizations=16,
                                  eval_realizations=16, eval_episodes=2, layouts=(0,), seeds=(0,))
    """the IM -> FM study's budget (``lere reproduce --only imfm``; not part of a default run)"""


# smoke trains the default (shared) learner; quick and standard its measured cheaper variant (a quarter of the update
# arithmetic per transition: hidden 128 x 128, an update every 8 slots; 3.4x the paper learner's training throughput
# and within noise of the default at 600 episodes, docs/design.md "Learner"), so that standard's policies can level
# off within its wall budget; paper trains the paper's MADDPG (Section VI-B, the Table's values). The report says
# which.
_PAPER_LEARNER = MappingProxyType(dict(PAPER_MADDPG))
_FAST_LEARNER = MappingProxyType({"hidden": (128, 128), "update_every": 8})
# A quick training makes ~150 critic updates: the critic is then too young for its action gradient, which at the
# default anchor (0.02, chosen on 600-episode runs) saturated actors and stacked the UAVs in a corner within the
# budget (LERE-FM seed 0 on layout 0: S_ep 1.05). A five times stronger anchor keeps the actor near its prior
# while it improves on it (docs/design.md "Learner", anchor). Standard's ~2400 updates take the default anchor.
_QUICK_LEARNER = MappingProxyType({**_FAST_LEARNER, "shared": {"anchor_weight": 0.1}})


# The IM -> FM study at the paper's T = 100 slots, 3 layouts x 3 seeds: the paper's learner (an update every slot,
# ~3 s per episode on one core) for 200 episodes, where its test S_ep on layout 0 has levelled off (a probe: 4.44,
# 5.72, 5.84 after 100, 150, 200 episodes), the default learner for 200 too (~2 s per episode), and 3x the IM
# training for the absolute action form; ~10 h of one core.
_IMFM_STANDARD = ImfmBudget(episodes_paper=200, episodes_default=200, episode_length=100, realizations=200,
                            eval_realizations=500, eval_episodes=20, layouts=(0, 1, 2), seeds=(0, 1, 2))

PRESETS: dict[str, ReproducePreset] = {
    "smoke": ReproducePreset(
        name="smoke", episodes=2, episode_length=8, realizations=16, eval_realizations=32, seeds=(0,),
        eval_episodes=1, antennas=(6,), scales=((2, 4), (4, 10)), flight_preset="smoke",
        lere_iterations=1, lere_candidates=2, eureka_iterations=1, eureka_candidates=2, evolution_episodes=2,
        oracle_layouts=1, oracle_generations=1, oracle_static_generations=2, workers=2),
    # quick: every experiment on one layout in minutes; its policies have not levelled off, which its claims say.
    "quick": ReproducePreset(
        name="quick", episodes=40, episode_length=40, realizations=64, eval_realizations=200, seeds=(0, 1),
        eval_episodes=4, antennas=(4, 6, 8), scales=((3, 8), (4, 10)), flight_preset="quick",
        lere_iterations=2, lere_candidates=2, eureka_iterations=1, eureka_candidates=3, evolution_episodes=10,
        oracle_layouts=2, oracle_generations=4, oracle_static_generations=30, workers=2,
        maddpg=_QUICK_LEARNER,
        imfm=ImfmBudget(episodes_paper=30, episodes_default=30, episode_length=40, realizations=64,
                        eval_realizations=200, eval_episodes=4, layouts=(0,), seeds=(0, 1))),
    # standard: every claim on 3 fixed layouts x 3 training seeds with 20 test episodes, at a main budget where the
    # policies level off: 300 episodes of 40 slots (12 000 env steps, ~1 300 updates of the cheaper learner; a probe
    # on layout 0, lere_opt under FM, held S_ep 4.7-5.5 from episode 80 to 400 after a dip at 60). Each evolution
    # variant trains its candidates for 100 episodes, then every variant's best reward is retrained at the main
    # budget. Sized from measured costs (~110 s of one core per main job, evaluations included) to ~3.5 h on 2
    # cores; resumable.
    "standard": ReproducePreset(
        name="standard", episodes=300, episode_length=40, realizations=100, eval_realizations=500, seeds=(0, 1, 2),
        eval_episodes=20, antennas=(4, 6, 8), scales=((3, 8), (4, 10), (6, 16)), flight_preset="quick",
        lere_iterations=2, lere_candidates=2, eureka_iterations=2, eureka_candidates=2, evolution_episodes=100,
        oracle_layouts=3, oracle_generations=6, oracle_static_generations=40, workers=2, layout_seeds=(0, 1, 2),
        maddpg=_FAST_LEARNER, imfm=_IMFM_STANDARD),
    "paper": ReproducePreset(
        name="paper", episodes=1500, episode_length=100, realizations=200, eval_realizations=1000,
        seeds=(0, 1, 2), eval_episodes=20, antennas=(2, 4, 6, 8, 10), scales=((3, 8), (4, 10), (5, 12), (6, 16)),
        flight_preset="paper", lere_iterations=3, lere_candidates=3, eureka_iterations=5, eureka_candidates=16,
        evolution_episodes=1500, oracle_layouts=5, oracle_generations=40, oracle_static_generations=200, workers=2,
        layout_seeds=(0, 1, 2), maddpg=_PAPER_LEARNER,
        imfm=ImfmBudget(episodes_paper=1500, episodes_default=1500, episode_length=100, realizations=200,
                        eval_realizations=1000, eval_episodes=20, layouts=(0, 1, 2), seeds=(0, 1, 2))),
}


def get_preset(name: str) -> ReproducePreset:
    """The preset called ``name``; an unknown name lists the valid ones."""
    return lookup(PRESETS, name)
