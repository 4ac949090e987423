"""The policy protocol every controller of the env implements (learned actors and baselines alike).

A policy sees the stacked observations (M, O) and the env (for privileged, non-learning baselines
that read e.g. UE positions) and returns the stacked actions (M, 3+K) in [-1, 1]; the env maps them
(``lere.env.actions``) and evaluates every policy with the same metrics.

A policy without per-episode state may also offer ``act_batch(obs (E, M, O), envs) -> (E, M, 3+K)``,
the actions ``act`` gives for each of E episodes (``envs``: the sub-environments of a
``UavCellFreeVecEnv``); evaluation then runs its test episodes on the batched environment. A policy
that keeps state from ``reset(env)`` (a plan, a noise stream) has no ``act_batch`` and runs one episode
at a time.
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
