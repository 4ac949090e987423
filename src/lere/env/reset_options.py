"""The ``options`` of ``UavCellFreeEnv.reset``: fixed UE positions, UAV positions or UAV velocities."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from lere.config import ScenarioConfig

__all__ = ["OPTION_KEYS", "parse_reset_options"]

OPTION_KEYS = ("ue_positions", "uav_positions", "uav_velocities")


def parse_reset_options(options: dict | None, config: ScenarioConfig) -> dict[str, np.ndarray]:
    """The validated reset options (checked before anything of the env changes); unknown keys are
    ignored with a warning pointing at the caller of ``reset_arrays``."""
    options = {} if options is None else options
    if not isinstance(options, dict):
        raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
    unknown = sorted(set(options) - set(OPTION_KEYS), key=str)
    if unknown:
        # A warning, not an error: PettingZoo's API test passes foreign options and expects them ignored.
        warnings.warn(f"reset options {unknown} are ignored; UavCellFreeEnv understands {list(OPTION_KEYS)}",
                      stacklevel=4)
    m, k = config.n_uavs, config.n_ues
    low = np.asarray(config.region_low, dtype=np.float64)
    high = np.asarray(config.region_high, dtype=np.float64)
    fixed: dict[str, np.ndarray] = {}
    if "ue_positions" in options:
        ue_xy = _check_option("ue_positions", options["ue_positions"], (k, 2))
        area = np.asarray(config.area_size, dtype=np.float64)
        if np.any(ue_xy < 0.0) or np.any(ue_xy > area):
            raise ValueError(f"options['ue_positions'] must lie in the area [0, {area.tolist()}]")
        fixed["ue_positions"] = ue_xy
    if "uav_positions" in options:
        q0 = _check_option("uav_positions", options["uav_positions"], (m, 3))
        if np.any(q0 < low) or np.any(q0 > high):
            raise ValueError(f"options['uav_positions'] must lie in Q = [{low.tolist()}, {high.tolist()}]")
        fixed["uav_positions"] = q0
    if "uav_velocities" in options:
        fixed["uav_velocities"] = _check_option("uav_velocities", options["uav_velocities"], (m, 3))
    return fixed


def _check_option(name: str, value: Any, shape: tuple[int, int]) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"options[{name!r}] must be a numeric array of shape {shape}: {exc}") from exc
    if arr.shape != shape:
        raise ValueError(f"options[{name!r}] must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"options[{name!r}] must be finite")
    return arr
