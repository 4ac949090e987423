"""Downlink precoders built from the channel estimates (Section II-C).

A precoder maps the estimates ``ghat`` (A, r, N, K), the deterministic part of the L-MMSE matrix
``z_const = p sum_l C_ml + sigma^2 I`` (A, N, N) and the UL power ``p`` to the unnormalised
precoding vectors v_mk, (A, r, N, K). The power normalisation eta_mk is applied in the SINR.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["PRECODERS", "lmmse_precoder", "mr_precoder", "get_precoder"]

Precoder = Callable[[np.ndarray, np.ndarray, float], np.ndarray]


def lmmse_precoder(ghat: np.ndarray, z_const: np.ndarray, ul_power: float) -> np.ndarray:
    """v_mk = p_k (sum_l p_l (ghat_ml ghat_ml^H + C_ml) + sigma^2 I)^{-1} ghat_mk, Eq. (lmmse).

    The matrix is the same for every k, so one solve per AP and realization covers all K UEs.
    """
    z = ul_power * (ghat @ np.conj(np.swapaxes(ghat, -1, -2))) + z_const[:, None]
    return ul_power * np.linalg.solve(z, ghat)


def mr_precoder(ghat: np.ndarray, z_const: np.ndarray, ul_power: float) -> np.ndarray:
    """Maximum-ratio precoding v_mk = ghat_mk (reference and closed-form checks)."""
    del z_const, ul_power  # MR ignores the interference structure
    return ghat


PRECODERS: dict[str, Precoder] = {"lmmse": lmmse_precoder, "mr": mr_precoder}


def get_precoder(name: str) -> Precoder:
    """The precoder called ``name``; ValueError listing the valid names otherwise."""
    if not isinstance(name, str) or name not in PRECODERS:
        raise ValueError(f"precoder = {name!r} is not one of {sorted(PRECODERS)}")
    return PRECODERS[name]
