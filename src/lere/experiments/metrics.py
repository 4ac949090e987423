"""Task-level metrics of Section VIII, exactly as the paper defines them.

``S_ep`` (mean SE over the last slots of an episode) and ``PER_ep`` (mean PER over UAVs and
slots) are computed by the environment; these functions compute the same quantities from logged
arrays, and the cross-evaluation deltas of Table "Matched and Mismatched Test Results".
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

__all__ = ["s_ep", "per_ep", "delta_drop", "delta_gain", "mean_ci95", "crossed_interval"]


def s_ep(se_mean_per_slot: Sequence[float], window: int = 5) -> float:
    """S_ep: average of the slot-mean SE over the last ``window`` slots [bit/s/Hz]."""
    values = np.asarray(se_mean_per_slot, dtype=np.float64)
    if values.ndim != 1 or values.size == 0:
        raise ValueError(f"se_mean_per_slot must be a non-empty 1-D sequence, got shape {values.shape}")
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    return float(values[-window:].mean())


def per_ep(per: np.ndarray) -> float:
    """PER_ep: mean PER over all UAVs and all slots of an episode (``per`` shaped (T, M))."""
    values = np.asarray(per, dtype=np.float64)
    if values.ndim != 2 or values.size == 0:
        raise ValueError(f"per must be a non-empty (T, M) array, got shape {values.shape}")
    return float(values.mean())


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite S_ep, got {value!r}")


def delta_drop(s_im_im: float, s_im_fm: float) -> float:
    """Delta_drop [%]: relative S_ep loss of an IM-trained policy tested under FM instead of IM."""
    _check_positive("s_im_im", s_im_im)
    return 100.0 * (s_im_im - s_im_fm) / s_im_im


def delta_gain(s_fm_fm: float, s_im_fm: float) -> float:
    """Delta_gain [%]: relative S_ep gain under FM tests of the FM-trained policy over its IM-trained twin."""
    _check_positive("s_im_fm", s_im_fm)
    return 100.0 * (s_fm_fm - s_im_fm) / s_im_fm


def mean_ci95(values: Sequence[float]) -> tuple[float, float]:
    """Mean and half-width of the two-sided 95 % Student-t interval (0 for a single value)."""
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        raise ValueError("values must not be empty")
    if x.size == 1:
        return float(x[0]), 0.0
    half = stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
    return float(x.mean()), float(half)


def crossed_interval(strata: Sequence[np.ndarray], level: float = 0.95) -> tuple[float, tuple[float, float] | None]:
    """Mean and Student-t interval of a difference measured on training seeds x test seeds, per stratum.

    ``strata[l]`` is an (S, T_l) array: row i one training seed, column t one test seed, both shared by every
    cell of the stratum (a user layout), so the estimate's error has a training-seed part and a test-seed part.
    The mean over test seeds hides the first and the mean over training seeds the second; here each stratum's
    variance is (variance of its row means) / S + (variance of its column means) / T_l, which counts the
    interaction twice (conservative), the strata weigh equally, and the degrees of freedom are
    Welch-Satterthwaite's. The interval is None when no component can be estimated (one training seed and one
    test seed in every stratum).
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")
    if len(strata) == 0:
        raise ValueError("strata must hold at least one (training seeds, test seeds) array")
    means, parts = [], []                                       # parts: (variance component, its dof)
    for k, d in enumerate(strata):
        x = np.asarray(d, dtype=np.float64)
        if x.ndim != 2 or x.size == 0 or not np.isfinite(x).all():
            raise ValueError(f"strata[{k}] must be a non-empty finite (training seeds, test seeds) array, "
                             f"got shape {x.shape}")
        means.append(x.mean())
        for axis, n in ((1, x.shape[0]), (0, x.shape[1])):     # row means over seeds, column means over tests
            if n > 1:
                parts.append((x.mean(axis=axis).var(ddof=1) / n / len(strata) ** 2, n - 1))
    mean = float(np.mean(means))
    if not parts:
        return mean, None
    var = sum(v for v, _ in parts)
    if var == 0.0:
        return mean, (mean, mean)
    dof = var ** 2 / sum(v ** 2 / n for v, n in parts)
    half = stats.t.ppf(0.5 + level / 2.0, dof) * math.sqrt(var)
    return mean, (mean - float(half), mean + float(half))
