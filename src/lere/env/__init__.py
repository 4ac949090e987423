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

The env is physics and radio: ``step_record`` returns the observations and the slot's
:class:`~lere.record.StepRecord`; the reward (a function of that record) is applied by the PettingZoo face
(``step`` / ``step_arrays``, with the env's ``reward``) or by the caller (:mod:`lere.marl.rollout`).
"""

from lere.env.observation import observation_dim, observation_layout
from lere.env.policy import Policy
from lere.env.uav_env import ENV_VERSION, MOTIONS, UavCellFreeEnv
from lere.env.vec_env import UavCellFreeVecEnv
from lere.record import EpisodeRecord, StepRecord

__all__ = ["UavCellFreeEnv", "UavCellFreeVecEnv", "StepRecord", "EpisodeRecord", "Policy", "ENV_VERSION",
           "MOTIONS", "observation_layout", "observation_dim"]
