"""The learner protocol the trainer, evaluation and the evolution engine rely on, and the factory.

A learner acts (``act``, ``behaviour_action``), says when to learn (``update_due``), learns from a
replay minibatch (``update``), exposes its deterministic policy and round-trips its full state.
``MaddpgConfig.learner`` names the implementation: ``LEARNERS`` maps names to constructors, so a new
algorithm is one more class and one more entry here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch

from lere.config import MaddpgConfig, ScenarioConfig
from lere.env.observation import observation_dim
from lere.marl.maddpg import MADDPG, MaddpgPolicy
from lere.marl.replay import Batch
from lere.marl.shared_learner import SharedMADDPG

__all__ = ["Learner", "LEARNERS", "make_learner"]


@runtime_checkable
class Learner(Protocol):
    n_agents: int
    obs_dim: int
    action_dim: int
    config: MaddpgConfig
    episode: int
    updates: int

    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray: ...

    def behaviour_action(self, obs: np.ndarray, step: int) -> np.ndarray: ...

    def update_due(self, steps_done: int, buffer_size: int) -> bool: ...

    def update(self, batch: Batch) -> dict[str, float]: ...

    def policy(self, name: str = "maddpg") -> MaddpgPolicy: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


def _paper(scenario: ScenarioConfig, config: MaddpgConfig, device: str | torch.device, seed: int) -> MADDPG:
    return MADDPG(scenario.n_uavs, observation_dim(scenario), 3 + scenario.n_ues, config, device=device, seed=seed)


def _shared(scenario: ScenarioConfig, config: MaddpgConfig, device: str | torch.device, seed: int) -> SharedMADDPG:
    return SharedMADDPG(scenario, config, device=device, seed=seed)


LEARNERS: dict[str, Callable[[ScenarioConfig, MaddpgConfig, str | torch.device, int], Learner]] = {
    "paper": _paper,
    "shared": _shared,
}
"""MaddpgConfig.learner -> constructor (scenario, config, device, seed)"""


def make_learner(scenario: ScenarioConfig, config: MaddpgConfig, device: str | torch.device = "cpu",
                 seed: int = 0) -> Learner:
    """The learner ``config.learner`` names, for ``scenario``'s dimensions."""
    if config.learner not in LEARNERS:
        raise ValueError(f"unknown learner {config.learner!r}; valid: {sorted(LEARNERS)}")
    return LEARNERS[config.learner](scenario, config, device, int(seed))
