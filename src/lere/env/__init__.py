"""The multi-UAV cell-free massive MIMO environment (PettingZoo ``ParallelEnv``), its action mapping,
observations, step records and the policy protocol.

    from lere.env import UavCellFreeEnv
    env = UavCellFreeEnv(motion="fm")
    obs = env.reset_arrays(seed=0)                  # (M, O) float32
    obs, rewards, done, info = env.step_arrays(actions)   # actions (M, 3+K) in [-1, 1]
"""

from lere.env.observation import observation_dim, observation_layout
from lere.env.policy import Policy
from lere.env.record import EpisodeRecord, StepRecord
from lere.env.uav_env import MOTIONS, UavCellFreeEnv

__all__ = ["UavCellFreeEnv", "StepRecord", "EpisodeRecord", "Policy", "MOTIONS", "observation_layout",
           "observation_dim"]
