"""Every command's presets: the same names everywhere (``lere.presets.PRESET_NAMES``), and the train and evolve
``standard`` presets equal to what ``lere reproduce --preset standard`` trains and evolves with."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from lere.config import LereConfig, flat_config_dict
from lere.evolution.presets import EVOLVE_PRESETS, apply_evolve_preset
from lere.experiments.core import ReproContext
from lere.experiments.flight_errors import PRESETS as FLIGHT_PRESETS
from lere.experiments.presets import PRESETS as REPRODUCE_PRESETS
from lere.marl.presets import TRAIN_PRESETS, apply_preset
from lere.presets import PRESET_NAMES

# where a reproduction's runs differ from a command's on purpose: its learning curves' own seeds, the fixed layouts
_APART = {"maddpg": {"eval_seed", "episodes"}, "scenario": {"ue_layout", "layout_seed"},
          "evolution": {"method", "workers", "backend", "address"}}


def _same(a: LereConfig, b: LereConfig) -> None:
    da, db = flat_config_dict(a), flat_config_dict(b)
    for section in ("scenario", "maddpg", "evolution"):
        for key in set(da[section]) | set(db[section]):
            if key not in _APART.get(section, ()):
                assert da[section][key] == db[section][key], f"{section}.{key}: {da[section][key]} vs {db[section][key]}"


def test_every_command_has_every_preset():
    for table in (TRAIN_PRESETS, EVOLVE_PRESETS, FLIGHT_PRESETS, REPRODUCE_PRESETS):
        assert tuple(table) == PRESET_NAMES


def test_standard_train_and_evolve_presets_are_the_standard_reproduction_s():
    standard = REPRODUCE_PRESETS["standard"]
    ctx = ReproContext(preset=standard, base=LereConfig(), out=Path("unused"))
    train = apply_preset(LereConfig(), "standard")
    assert train.maddpg.episodes == standard.episodes
    _same(train, ctx.config())
    evolve = apply_evolve_preset(LereConfig(), "standard")
    repro = ctx.config(episodes=standard.evolution_episodes)
    repro = dataclasses.replace(repro, evolution=dataclasses.replace(
        repro.evolution, iterations=standard.lere_iterations, candidates=standard.lere_candidates,
        eureka_iterations=standard.eureka_iterations, eureka_candidates=standard.eureka_candidates,
        train_episodes=standard.evolution_episodes, eval_episodes=standard.eval_episodes))
    _same(evolve, repro)
    assert FLIGHT_PRESETS["standard"] == FLIGHT_PRESETS[standard.flight_preset]
