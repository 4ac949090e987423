"""Pilot assignment (Bjornson & Sanguinetti 2020, Alg. 1; docs/design.md)."""

from __future__ import annotations

import numpy as np

__all__ = ["assign_pilots"]


def assign_pilots(beta: np.ndarray, n_pilots: int) -> np.ndarray:
    """Pilot index w_k in 0..tau_p-1 for every UE, from the large-scale gains beta (M, K).

    The first tau_p UEs get orthogonal pilots; each further UE k takes the pilot with the least
    contamination sum_{i<k, w_i=t} beta_{m* i} at its master AP m* = argmax_m beta_mk.
    """
    n_ues = beta.shape[1]
    pilot = np.empty(n_ues, dtype=np.int64)
    first = min(n_pilots, n_ues)
    pilot[:first] = np.arange(first)
    for k in range(first, n_ues):
        master = int(np.argmax(beta[:, k]))
        contamination = np.bincount(pilot[:k], weights=beta[master, :k], minlength=n_pilots)
        pilot[k] = int(np.argmin(contamination))
    return pilot
