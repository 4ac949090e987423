"""EvolutionConfig: the method picks its own budget, bad values name the field, presets stay valid."""

from __future__ import annotations

import pytest

from lere.config import ConfigError, EvolutionConfig, LereConfig
from lere.evolution.presets import EVOLVE_PRESETS, apply_evolve_preset


def test_method_selects_the_paper_budgets():
    lere, eureka = EvolutionConfig(), EvolutionConfig(method="eureka")
    assert (lere.rounds, lere.per_round) == (3, 3)          # I = 3 after the initial round, C = 3
    assert (eureka.rounds, eureka.per_round) == (5, 16)     # Eureka: 1 + 5 rounds of 16
    custom = EvolutionConfig(method="eureka", eureka_iterations=2, eureka_candidates=4, iterations=9)
    assert (custom.rounds, custom.per_round) == (2, 4)


@pytest.mark.parametrize("kwargs, field", [
    ({"method": "random-search"}, "method"), ({"designer": "gpt"}, "designer"), ({"candidates": 0}, "candidates"),
    ({"rlac_well_fraction": 0.0}, "rlac_well_fraction"), ({"rlac_well_fraction": 0.6}, "rlac_well_fraction"),
    ({"temperature": 3.0}, "temperature"), ({"backend": "slurm"}, "backend"), ({"relabel": 1}, "relabel"),
    ({"request_timeout": 0.0}, "request_timeout"), ({"motion": "teleport"}, "motion"),
])
def test_bad_values_name_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=f"EvolutionConfig.{field}"):
        EvolutionConfig(**kwargs)


def test_presets_override_only_budgets():
    smoke, paper = apply_evolve_preset(LereConfig(), "smoke"), apply_evolve_preset(LereConfig(), "paper")
    assert smoke.scenario.episode_length == 8 and smoke.evolution.train_episodes == 2
    assert smoke.scenario.radio.n_antennas == paper.scenario.radio.n_antennas == 6   # physics untouched
    assert paper.scenario.episode_length == 100                                       # the paper's T
    assert (paper.evolution.rounds, paper.evolution.per_round) == (3, 3)
    eureka = paper.evolution.__class__(**{**vars(paper.evolution), "method": "eureka"})
    assert (eureka.rounds, eureka.per_round) == (5, 16)
    for name in EVOLVE_PRESETS:
        cfg = apply_evolve_preset(LereConfig(), name)
        assert cfg.scenario.se_window <= cfg.scenario.episode_length
    with pytest.raises(ValueError, match="preset"):
        apply_evolve_preset(LereConfig(), "huge")
