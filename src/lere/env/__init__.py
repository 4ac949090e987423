"""The multi-UAV cell-free massive MIMO environment (PettingZoo ``ParallelEnv``), its action mapping,
observations, step records and the policy protocol.

    from lere.env import UavCellFreeEnv
    env = UavCellFreeEnv(motion="fm")
    obs = env.reset_arrays(seed=0)                  # (M, O) float32
    obs, rewards, done, info = env.step_arrays(actions)   # actions (M, 3+K) in [-1, 1]

    from lere.env import UavCellFreeVecEnv          # E episodes per step, each as it runs alone
    vec = UavCellFreeVecEnv(motion="fm", num_envs=4)
    obs = vec.reset_arrays(seeds=[0, 1, 2, 3])      # (E, M, O)
    obs, rewards, done, infos = vec.step_arrays(actions)  # actions (E, M, 3+K); rewards (E, M), done (E,)

The environment (numba, pettingzoo) is imported on first use, so ``lere.env.record`` stays light for
the reward library and its screening child processes.
"""

from importlib import import_module
from typing import Any

from lere.env.record import EpisodeRecord, StepRecord

__all__ = ["UavCellFreeEnv", "UavCellFreeVecEnv", "StepRecord", "EpisodeRecord", "Policy", "MOTIONS",
           "observation_layout", "observation_dim"]

_LAZY = {"UavCellFreeEnv": "lere.env.uav_env", "UavCellFreeVecEnv": "lere.env.vec_env", "MOTIONS": "lere.env.uav_env",
         "Policy": "lere.env.policy", "observation_layout": "lere.env.observation",
         "observation_dim": "lere.env.observation"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'lere.env' has no attribute {name!r}")
