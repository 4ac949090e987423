"""Two plain reference policies: uniformly random actions, and hovering with uniform power."""

from __future__ import annotations

import numpy as np

from lere.config import is_integer
from lere.env.actions import power_to_action
from lere.env.uav_env import UavCellFreeEnv

__all__ = ["RandomPolicy", "HoverPolicy"]


class RandomPolicy:
    """Actions uniform in [-1, 1]^(3+K) per UAV and slot.

    Its generator is rebuilt in ``reset`` from ``(seed, env.episode_seed)``, so an episode's actions
    depend only on the policy seed and the env's episode, not on what ran before.
    """

    name = "random"

    def __init__(self, seed: int = 0) -> None:
        if not is_integer(seed, 0):
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        self.seed = int(seed)
        self._rng = np.random.default_rng(self.seed)

    def reset(self, env: UavCellFreeEnv) -> None:
        episode = 0 if env.episode_seed is None else env.episode_seed
        self._rng = np.random.default_rng(np.random.SeedSequence([self.seed, episode]))

    def act(self, obs: np.ndarray, env: UavCellFreeEnv) -> np.ndarray:
        return self._rng.uniform(-1.0, 1.0, size=(env.n_agents, env.action_dim))


class HoverPolicy:
    """Zero position action (target = current realized position) and uniform power rho = 1/K."""

    name = "hover"

    def __init__(self, seed: int = 0) -> None:
        # ``seed`` only keeps the factory signature uniform: the policy is deterministic.
        if not is_integer(seed, 0):
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")

    def reset(self, env: UavCellFreeEnv) -> None:
        return None

    def act(self, obs: np.ndarray, env: UavCellFreeEnv) -> np.ndarray:
        m, k = env.n_agents, env.config.n_ues
        a_rho = power_to_action(np.full((m, k), 1.0 / k), env.config, env.ue_order)
        return np.concatenate([np.zeros((m, 3)), a_rho], axis=1)
