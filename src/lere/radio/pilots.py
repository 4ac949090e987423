"""Pilot assignment (Bjornson & Sanguinetti 2020, Alg. 1; docs/design.md)."""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["assign_pilots"]


def assign_pilots(beta: np.ndarray, n_pilots: int) -> np.ndarray:
    """Pilot index w_k in 0..tau_p-1 for every UE, from the large-scale gains beta (M, K).

    The first tau_p UEs get orthogonal pilots; each further UE k takes the pilot with the least
    contamination sum_{i<k, w_i=t} beta_{m* i} at its master AP m* = argmax_m beta_mk (ties: the
    lowest index, as numpy's argmax and argmin).
    """
    return _assign(np.ascontiguousarray(beta, dtype=np.float64), int(n_pilots))


@numba.njit(cache=True)
def _assign(beta: np.ndarray, n_pilots: int) -> np.ndarray:
    """Compiled: the loop over UEs is sequential and runs every slot, where numpy's calls cost more than it."""
    n_aps, n_ues = beta.shape
    pilot = np.empty(n_ues, dtype=np.int64)
    first = min(n_pilots, n_ues)
    for k in range(first):
        pilot[k] = k
    contamination = np.empty(n_pilots)
    for k in range(first, n_ues):
        master = 0
        for m in range(1, n_aps):
            if beta[m, k] > beta[master, k]:
                master = m
        contamination[:] = 0.0
        for i in range(k):  # in the order of np.bincount's weighted sums
            contamination[pilot[i]] += beta[master, i]
        best = 0
        for t in range(1, n_pilots):
            if contamination[t] < contamination[best]:
                best = t
        pilot[k] = best
    return pilot
