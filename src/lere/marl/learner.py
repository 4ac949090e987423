"""The learner protocol the trainer, evaluation and the evolution engine rely on, and the registry.

A learner acts (``act``, ``behaviour_action``), says when to learn (``update_due``), learns from a
replay minibatch (``update``), exposes its deterministic policy and round-trips its full state.
``MaddpgConfig.learner`` names the implementation: ``LEARNERS`` maps a name to the learner class and its
config class, ``MaddpgConfig``'s section of that name (the fields only that learner reads). A new algorithm is
its module, its config class with the section and the name's choice in :mod:`lere.config` (below every learner,
so that a config file is validated when it is read), one entry here and its tests, which run over ``LEARNERS``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch

from lere.config import MaddpgConfig, PaperConfig, ScenarioConfig, SharedConfig
from lere.marl.maddpg import MADDPG, MaddpgPolicy
from lere.marl.replay import Batch
from lere.marl.shared_learner import SharedMADDPG

__all__ = ["Learner", "LearnerSpec", "LEARNERS", "make_learner", "check_device"]


@runtime_checkable
class Learner(Protocol):
    n_agents: int
    obs_dim: int
    action_dim: int
    config: MaddpgConfig
    episode: int
    updates: int

    @classmethod
    def for_scenario(cls, scenario: ScenarioConfig, config: MaddpgConfig, device: str | torch.device,
                     seed: int) -> Learner: ...

    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray: ...

    def behaviour_action(self, obs: np.ndarray, step: int) -> np.ndarray: ...

    def update_due(self, steps_done: int, buffer_size: int) -> bool: ...

    def update(self, batch: Batch) -> dict[str, float]: ...

    def policy(self, name: str = "maddpg") -> MaddpgPolicy: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


@dataclass(frozen=True)
class LearnerSpec:
    """A registered learner: its class (built by ``for_scenario``) and its config class (``MaddpgConfig.<name>``)."""

    learner: type
    config: type


LEARNERS: dict[str, LearnerSpec] = {
    "paper": LearnerSpec(MADDPG, PaperConfig),
    "shared": LearnerSpec(SharedMADDPG, SharedConfig),
}
"""MaddpgConfig.learner -> the learner class and its config class"""


def make_learner(scenario: ScenarioConfig, config: MaddpgConfig, device: str | torch.device = "cpu",
                 seed: int = 0) -> Learner:
    """The learner ``config.learner`` names, for ``scenario``'s dimensions."""
    if config.learner not in LEARNERS:
        raise ValueError(f"unknown learner {config.learner!r}; valid: {sorted(LEARNERS)}")
    return LEARNERS[config.learner].learner.for_scenario(scenario, config, device, int(seed))


def check_device(device: str | torch.device) -> torch.device:
    """``device`` as a torch device a learner can run on here; anything else is a ValueError."""
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise ValueError(f"device must be 'cpu' or 'cuda[:i]', got {device!r}") from exc
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError("device='cuda' was requested but no CUDA GPU is available; use device='cpu'")
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"device must be 'cpu' or 'cuda[:i]', got {device!r}")
    return dev
