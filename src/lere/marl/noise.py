"""Gaussian exploration noise with a linear per-episode decay, and the uniform warm-up actions.

std(e) = std_start + (std_end - std_start) * min(e / decay_episodes, 1) for episode e = 0, 1, ...:
wide exploration while the critic is still poor, then a small residual std (DESIGN choice; the paper
does not state its exploration process). Noise is added to the actor's tanh output and the sum is
clipped to the action box [-1, 1]. Before ``warmup_steps`` the trainer acts uniformly at random in
the box instead. One numpy Generator draws both; its state is part of a checkpoint.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["GaussianNoise"]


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
