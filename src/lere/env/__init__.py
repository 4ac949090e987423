"""The multi-UAV cell-free massive MIMO environment (PettingZoo ``ParallelEnv``), its action mapping,
observations, step records and the policy protocol.

    from lere.env import UavCellFreeEnv
    env = UavCellFreeEnv(motion="fm")
    obs = env.reset_arrays(seed=0)                  # (M, O) float32
    obs, rewards, done, info = env.step_arrays(actions)   # actions (M, 3+K) in [-1, 1]

The environment (numba, pettingzoo) is imported on first use, so ``lere.env.record`` stays light for
the reward library and its screening child processes.
"""

from importlib import import_module
from typing import Any

from lere.env.record import EpisodeRecord, StepRecord

__all__ = ["UavCellFreeEnv", "StepRecord", "EpisodeRecord", "Policy", "MOTIONS", "observation_layout",
           "observation_dim"]

_LAZY = {"UavCellFreeEnv": "lere.env.uav_env", "MOTIONS": "lere.env.uav_env", "Policy": "lere.env.policy",
         "observation_layout": "lere.env.observation", "observation_dim": "lere.env.observation"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'lere.env' has no attribute {name!r}")
