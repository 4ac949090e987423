"""The one preset mechanism: a preset is a named entry of a table, looked up with :func:`get_preset`; a config
preset is a nested dict of ``LereConfig`` overrides (``{"scenario": {...}, "maddpg": {...}, "evolution": {...}}``)
applied with :func:`apply_overrides`.

``lere train`` (``lere.marl.TRAIN_PRESETS``) and ``lere evolve`` (``lere.evolution.presets.EVOLVE_PRESETS``) are
config presets; ``lere reproduce`` (``lere.experiments.presets.PRESETS``) looks up budget records, whose config
part :class:`lere.experiments.core.ReproContext` derives from them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, TypeVar

from lere.config import LereConfig, config_from_dict, config_to_dict

__all__ = ["get_preset", "merge_overrides", "apply_overrides"]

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
