"""The one preset mechanism: a preset is a named entry of a table, looked up with :func:`get_preset`; every
command's table holds the same names, :data:`PRESET_NAMES`. A config preset is a nested dict of ``LereConfig``
overrides (``{"scenario": {...}, "maddpg": {...}, "evolution": {...}}``, no other keys: a training run's episode
count is ``maddpg.episodes``) applied with :func:`apply_overrides`.

``lere train`` (``lere.marl.TRAIN_PRESETS``) and ``lere evolve`` (``lere.evolution.presets.EVOLVE_PRESETS``) are
config presets; ``lere flight-errors`` (``lere.experiments.flight_errors.PRESETS``) and ``lere reproduce``
(``lere.experiments.presets.PRESETS``) look up budget records, from which the reproduction derives its configs
(:class:`lere.experiments.core.ReproContext`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, TypeVar

from lere.config import LereConfig, config_from_dict, config_to_dict

__all__ = ["PRESET_NAMES", "get_preset", "merge_overrides", "apply_overrides"]

PRESET_NAMES = ("smoke", "quick", "standard", "paper")
"""the presets of every command (the README's), smallest first; the commands' parsers offer these"""

T = TypeVar("T")


def get_preset(table: Mapping[str, T], name: str) -> T:
    """``table[name]``; an unknown name lists the valid ones."""
    try:
        return table[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; valid presets: {sorted(table)}") from None


def merge_overrides(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` merged in: nested mappings merge key by key, anything else replaces."""
    out = dict(base)
    for key, value in over.items():
        out[key] = merge_overrides(out[key], value) if isinstance(value, Mapping) and isinstance(out.get(key), dict) \
            else value
    return out


def apply_overrides(config: LereConfig, overrides: Mapping[str, Any]) -> LereConfig:
    """``config`` with the nested ``overrides``, validated like a TOML file."""
    return config_from_dict(LereConfig, merge_overrides(config_to_dict(config), overrides))
