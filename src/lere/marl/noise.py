"""Exploration noise with a linear per-episode decay (Gaussian or Ornstein-Uhlenbeck), and uniform warm-up actions.

std(e) = std_start + (std_end - std_start) * min(e / decay_episodes, 1) for episode e = 0, 1, ...:
wide exploration while the critic is still poor, then a small residual std (DESIGN choice; the paper
does not state its exploration process). Noise is added to the actor's tanh output and the sum is
clipped to the action box [-1, 1]. Before ``warmup_steps`` the trainer acts uniformly at random in
the box instead. One numpy Generator draws both; its state is part of a checkpoint.

:class:`OUNoise` replaces the independent draws by an Ornstein-Uhlenbeck process per action entry,
x <- (1 - theta) x + sigma sqrt(1 - (1 - theta)^2) N(0, 1), whose stationary std is sigma = std(e):
an offset persists for about 1/theta slots, long enough for a quadrotor to fly it (an independent
offset per slot is mostly averaged away by the flight dynamics). The process restarts at 0 in every
episode. :func:`make_noise` picks the process from ``MaddpgConfig.noise``.
"""

from __future__ import annotations

from typing import Any

from lere.config import MaddpgConfig

import numpy as np

__all__ = ["GaussianNoise", "OUNoise", "make_noise"]


class GaussianNoise:
    """Exploration noise for actions in [-1, 1]."""

    def __init__(self, std_start: float, std_end: float, decay_episodes: int, rng: np.random.Generator) -> None:
        if not (np.isfinite(std_start) and std_start >= 0):
            raise ValueError(f"std_start must be finite and >= 0, got {std_start!r}")
        if not (np.isfinite(std_end) and std_end >= 0):
            raise ValueError(f"std_end must be finite and >= 0, got {std_end!r}")
        if not isinstance(decay_episodes, int) or decay_episodes < 1:
            raise ValueError(f"decay_episodes must be an integer >= 1, got {decay_episodes!r}")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        self.std_start, self.std_end, self.decay_episodes = float(std_start), float(std_end), decay_episodes
        self.rng = rng

    def std(self, episode: int) -> float:
        """Noise std in episode ``episode`` (0-based)."""
        if episode < 0:
            raise ValueError(f"episode must be >= 0, got {episode}")
        frac = min(episode / self.decay_episodes, 1.0)
        return self.std_start + (self.std_end - self.std_start) * frac

    def perturb(self, actions: np.ndarray, episode: int) -> np.ndarray:
        """``clip(actions + N(0, std(episode)^2), -1, 1)`` as float32."""
        actions = np.asarray(actions, dtype=np.float32)
        noisy = actions + self.rng.normal(0.0, self.std(episode), size=actions.shape).astype(np.float32)
        return np.clip(noisy, -1.0, 1.0)

    def uniform(self, shape: tuple[int, ...]) -> np.ndarray:
        """Warm-up actions, uniform in [-1, 1]."""
        return self.rng.uniform(-1.0, 1.0, size=shape).astype(np.float32)

    def state_dict(self) -> dict[str, Any]:
        return {"rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]


class OUNoise(GaussianNoise):
    """Ornstein-Uhlenbeck exploration noise (see the module docstring); same interface as GaussianNoise."""

    def __init__(self, std_start: float, std_end: float, decay_episodes: int, theta: float,
                 rng: np.random.Generator) -> None:
        super().__init__(std_start, std_end, decay_episodes, rng)
        if not (np.isfinite(theta) and 0.0 < theta <= 1.0):
            raise ValueError(f"theta must lie in (0, 1], got {theta!r}")
        self.theta = float(theta)
        self._state: np.ndarray | None = None
        self._episode = -1

    def perturb(self, actions: np.ndarray, episode: int) -> np.ndarray:
        """``clip(actions + x, -1, 1)`` with x the process advanced one slot (restarted in a new episode)."""
        actions = np.asarray(actions, dtype=np.float32)
        if episode != self._episode or self._state is None or self._state.shape != actions.shape:
            self._state, self._episode = np.zeros(actions.shape), int(episode)
        decay = 1.0 - self.theta
        self._state = decay * self._state + self.std(episode) * np.sqrt(1.0 - decay * decay) \
            * self.rng.normal(size=actions.shape)
        return np.clip(actions + self._state.astype(np.float32), -1.0, 1.0)

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "ou_state": None if self._state is None else self._state.tolist(),
                "ou_episode": self._episode}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self._state = None if state["ou_state"] is None else np.asarray(state["ou_state"], dtype=np.float64)
        self._episode = int(state["ou_episode"])


def make_noise(config: MaddpgConfig, rng: np.random.Generator) -> GaussianNoise:
    """The exploration process ``config.noise`` names, with the config's std schedule."""
    if config.noise == "ou":
        return OUNoise(config.noise_std_start, config.noise_std_end, config.noise_decay_episodes,
                       config.ou_theta, rng)
    return GaussianNoise(config.noise_std_start, config.noise_std_end, config.noise_decay_episodes, rng)
