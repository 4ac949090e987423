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

__all__ = ["s_ep", "per_ep", "delta_drop", "delta_gain", "mean_ci95", "crossed_interval", "ratio_interval",
           "delta_drop_interval", "delta_gain_interval",
           "LEVEL_TOLERANCE_PCT", "MIN_CURVE_POINTS", "levelled_off"]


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


def ratio_interval(numerator: Sequence[np.ndarray], denominator: Sequence[np.ndarray],
                   level: float = 0.95) -> tuple[float, tuple[float, float] | None]:
    """The ratio of two means measured on the same cells, and its interval by the delta method.

    ``numerator[l]`` and ``denominator[l]`` are (S, T_l) arrays of one stratum (training seeds x test seeds, as in
    :func:`crossed_interval`), cell for cell the same training and test seed. The ratio is R = A / B with A and B
    the means over strata of each stratum's mean (strata weigh equally). To first order R - R_true is the mean of
    the cells z = (a - R b) / B, whose mean is 0 by construction; their crossed interval (training-seed and
    test-seed parts, Welch-Satterthwaite degrees of freedom) shifted to R is the interval. Delta_drop and
    Delta_gain are 100 (1 - R) and 100 (R - 1) of such ratios. None when no component can be estimated.
    """
    if len(numerator) != len(denominator) or not numerator:
        raise ValueError(f"numerator and denominator must hold the same number (>= 1) of strata, got "
                         f"{len(numerator)} and {len(denominator)}")
    a = [np.asarray(x, dtype=np.float64) for x in numerator]
    b = [np.asarray(y, dtype=np.float64) for y in denominator]
    for k, (x, y) in enumerate(zip(a, b)):
        if x.shape != y.shape:
            raise ValueError(f"stratum {k}: numerator {x.shape} and denominator {y.shape} must pair cell for cell")
    den = float(np.mean([y.mean() for y in b]))
    if not (math.isfinite(den) and den > 0.0):
        raise ValueError(f"the denominator's mean must be positive and finite, got {den!r}")
    ratio = float(np.mean([x.mean() for x in a])) / den
    _, ci = crossed_interval([(x - ratio * y) / den for x, y in zip(a, b)], level)
    return ratio, None if ci is None else (ratio + ci[0], ratio + ci[1])


MIN_CURVE_POINTS = 4
"""evaluations a learning curve needs before it can be judged levelled off or not"""
LEVEL_TOLERANCE_PCT = 5.0
"""a learning curve has levelled off when the data support no rise of this much [%] over its last quarter"""


def levelled_off(curves: Sequence[Sequence[float]], tolerance_pct: float = LEVEL_TOLERANCE_PCT) -> dict:
    """Whether learning curves (one per training run, test S_ep at the same periodic evaluations) have levelled off.

    Per run, the rise of the last quarter of the evaluations over the quarter before it, in percent of the
    latter; over runs, its mean and 95 % Student-t interval. ``levelled`` when the interval's upper end (the
    value itself for one run) lies below ``tolerance_pct``: a curve still rising by that much, or too noisy to
    rule it out, has not levelled off. ``levelled`` is None for curves of fewer than :data:`MIN_CURVE_POINTS`
    evaluations (a quarter of the curve must hold at least one).
    """
    values = np.asarray(curves, dtype=np.float64)
    if values.ndim != 2 or values.size == 0 or not np.isfinite(values).all():
        raise ValueError(f"curves must be a non-empty (runs, evaluations) array of finite values, got shape "
                         f"{values.shape}")
    points = values.shape[1]
    if points < MIN_CURVE_POINTS:
        return {"rise_pct": None, "ci95": None, "levelled": None, "runs": int(values.shape[0]), "points": points}
    q = max(1, points // 4)
    before, last = values[:, -2 * q:-q].mean(axis=1), values[:, -q:].mean(axis=1)
    rise = 100.0 * (last - before) / np.maximum(np.abs(before), 1e-12)
    mean, half = mean_ci95(rise)
    upper = mean + half
    ci = None if rise.size < 2 else [mean - half, upper]
    return {"rise_pct": mean, "ci95": ci, "levelled": bool(upper < tolerance_pct), "runs": int(values.shape[0]),
            "points": points}


def delta_drop_interval(s_im: Sequence[np.ndarray], s_fm: Sequence[np.ndarray], level: float = 0.95) \
        -> tuple[float, tuple[float, float] | None]:
    """Delta_drop [%] = 100 (1 - S_FM / S_IM) of IM-trained policies and its interval (:func:`ratio_interval`);
    ``s_im`` / ``s_fm``: per stratum, the (training seeds, test seeds) S_ep under IM and FM tests, cell for cell."""
    ratio, ci = ratio_interval(s_fm, s_im, level)
    return 100.0 * (1.0 - ratio), None if ci is None else (100.0 * (1.0 - ci[1]), 100.0 * (1.0 - ci[0]))


def delta_gain_interval(fm_trained: Sequence[np.ndarray], im_trained: Sequence[np.ndarray], level: float = 0.95) \
        -> tuple[float, tuple[float, float] | None]:
    """Delta_gain [%] = 100 (S_FM(FM-trained) / S_FM(IM-trained) - 1) and its interval (:func:`ratio_interval`);
    per stratum, the two policies' FM-test S_ep paired by training seed index and test seed."""
    ratio, ci = ratio_interval(fm_trained, im_trained, level)
    return 100.0 * (ratio - 1.0), None if ci is None else (100.0 * (ci[0] - 1.0), 100.0 * (ci[1] - 1.0))
