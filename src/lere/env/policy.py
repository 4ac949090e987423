"""The policy protocol every controller of the env implements (learned actors and baselines alike).

A policy sees the stacked observations (M, O) and the env (for privileged, non-learning baselines
that read e.g. UE positions) and returns the stacked actions (M, 3+K) in [-1, 1]; the env maps them
(``lere.env.actions``) and evaluates every policy with the same metrics.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from lere.env.uav_env import UavCellFreeEnv

__all__ = ["Policy"]


@runtime_checkable
class Policy(Protocol):
    """``reset(env)`` at the start of each episode (after ``env.reset``), then ``act`` once per slot."""

    name: str

    def reset(self, env: UavCellFreeEnv) -> None:
        """Prepare for the episode the env has just started."""

    def act(self, obs: np.ndarray, env: UavCellFreeEnv) -> np.ndarray:
        """Actions (M, 3+K) in [-1, 1] for the observations ``obs`` (M, O)."""
