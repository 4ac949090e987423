"""MADDPG under CTDE (Section VI-B): the paper's stacked per-UAV actors and centralized critics
(``MADDPG``) and the default shared learner (``SharedMADDPG``: shared actor, agent-centred twin
critic, residual heads on a K-means-PPA prior), training runs with checkpoints and exact resume, and
evaluation of any policy on fixed test seeds, all over one episode loop (``run_episode``).

    from lere.config import LereConfig
    from lere.marl import train, evaluate
    result = train(LereConfig(), reward="lere_opt", motion="fm", episodes=100, seed=0, out="runs/fm")
    ev = evaluate(result.agent.policy(), result.config.scenario, motion="fm", episodes=10)
    print(ev.S_ep_mean, ev.S_ep_ci, ev.PER_ep_mean)
"""

from lere.marl.evaluation import EvalResult, evaluate, t_interval
from lere.marl.learner import LEARNERS, Learner, make_learner
from lere.marl.maddpg import MADDPG, MaddpgPolicy
from lere.marl.noise import GaussianNoise, OUNoise
from lere.marl.replay import Batch, ReplayBuffer
from lere.marl.rollout import Rollout, Transition, episode_seed, run_episode, run_policy_episode
from lere.marl.shared_learner import SharedMADDPG
from lere.marl.rundir import load_run
from lere.marl.trainer import TRAIN_PRESETS, TrainResult, apply_preset, resolve_reward, train

__all__ = ["MADDPG", "SharedMADDPG", "Learner", "LEARNERS", "make_learner", "MaddpgPolicy", "ReplayBuffer", "Batch",
           "GaussianNoise", "OUNoise", "train", "TrainResult", "evaluate", "EvalResult", "t_interval", "load_run",
           "TRAIN_PRESETS", "apply_preset", "resolve_reward", "run_episode", "run_policy_episode", "Rollout",
           "Transition", "episode_seed"]
