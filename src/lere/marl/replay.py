"""Replay buffer D of joint transitions (xi, a_1..a_M, r_1..r_M, xi') (Section VI-B).

The global observation xi is the concatenation of the M local observations, so the buffer stores
the local observations ``obs (M, O)`` and reshapes them to xi on sampling; nothing is stored twice.
Every transition bootstraps: the environment's episodes end only by the time limit T, which is a
truncation, not a terminal state. A ring of fixed capacity (the oldest transition is overwritten),
float32, one numpy Generator for the minibatch indices; the whole buffer, its position and its RNG
state go into a checkpoint so a resumed run samples exactly what an uninterrupted one would.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lere.config import is_integer

__all__ = ["ReplayBuffer", "Batch"]


@dataclass(frozen=True)
class Batch:
    """A minibatch as float32 arrays: obs/next_obs (B, M, O), actions (B, M, A), rewards (B, M)."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray

    def __len__(self) -> int:
        return int(self.obs.shape[0])


class ReplayBuffer:
    """Fixed-capacity ring of joint transitions with uniform sampling."""

    _FIELDS = ("obs", "actions", "rewards", "next_obs")

    def __init__(self, capacity: int, n_agents: int, obs_dim: int, action_dim: int,
                 rng: np.random.Generator) -> None:
        for name, value in (("capacity", capacity), ("n_agents", n_agents), ("obs_dim", obs_dim),
                            ("action_dim", action_dim)):
            if not is_integer(value, 1):
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        self.capacity = int(capacity)
        self.shapes = {"obs": (n_agents, obs_dim), "actions": (n_agents, action_dim),
                       "rewards": (n_agents,), "next_obs": (n_agents, obs_dim)}
        self.data = {k: np.zeros((self.capacity, *s), dtype=np.float32) for k, s in self.shapes.items()}
        self.rng = rng
        self.pos = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, next_obs: np.ndarray) -> None:
        """Store one joint transition (shapes (M,O), (M,A), (M,), (M,O))."""
        for name, value in zip(self._FIELDS, (obs, actions, rewards, next_obs)):
            arr = np.asarray(value)
            if arr.shape != self.shapes[name]:
                raise ValueError(f"{name} must have shape {self.shapes[name]}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} contains non-finite values")
            self.data[name][self.pos] = arr
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int) -> Batch:
        """A uniform minibatch (with replacement across calls, without within one when possible)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        idx = self.rng.integers(0, self.size, size=batch_size)
        return Batch(**{k: self.data[k][idx] for k in self._FIELDS})

    def state_dict(self, include_data: bool = True) -> dict[str, Any]:
        """Position, size, RNG state and (``include_data``) the filled part of the arrays."""
        out: dict[str, Any] = {"capacity": self.capacity, "pos": self.pos, "size": self.size,
                               "shapes": {k: list(v) for k, v in self.shapes.items()},
                               "rng": self.rng.bit_generator.state}
        if include_data:
            out["data"] = {k: v[: self.size].copy() for k, v in self.data.items()}
        return out

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a buffer written by :meth:`state_dict` (with its data) into this buffer."""
        shapes = {k: tuple(v) for k, v in state["shapes"].items()}
        if state["capacity"] != self.capacity or shapes != self.shapes:
            raise ValueError(f"replay buffer state has capacity {state['capacity']} and shapes {shapes}; "
                             f"this buffer has capacity {self.capacity} and shapes {self.shapes}")
        if "data" not in state:
            raise ValueError("replay buffer state holds no data (the checkpoint was saved without the buffer)")
        size = int(state["size"])
        for k in self._FIELDS:
            arr = np.asarray(state["data"][k], dtype=np.float32)
            if arr.shape != (size, *self.shapes[k]):
                raise ValueError(f"replay buffer field {k} has shape {arr.shape}, expected {(size, *self.shapes[k])}")
            self.data[k][:size] = arr
            self.data[k][size:] = 0.0
        self.pos, self.size = int(state["pos"]), size
        self.rng.bit_generator.state = state["rng"]
