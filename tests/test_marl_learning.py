"""Evidence that training learns on the real environment: with a small budget, the trained policy's
S_ep on fixed test seeds beats the untrained policy's (same initial weights) on the same seeds.

A reduced task keeps it to under a minute on one core (so it runs in the default suite): M = 2 UAVs, K = 4 UEs, T = 20 slots, IM
execution, 8 Monte Carlo draws per training slot, 64x64 networks, reward = S_dl, 400 episodes (8000
updates). The budget settings (tau 0.01, gamma 0.9, wide initial noise) are the short-budget ones; the
paper's tau_s = 0.001 needs far more updates than a test can afford. Measured with seeds 0 and 1:
trained 5.54 and 6.24 bit/s/Hz against 3.41 and 3.38 untrained.
"""

import dataclasses

from lere.config import LereConfig
from lere.marl import MADDPG, evaluate, train

SE_ONLY = '''
import numpy as np

WEIGHTS = {"global": {"S_dl": 1.0}, "local": {}}


def global_terms(ctx):
    return {"S_dl": ctx.c.se_mean}


def local_terms(ctx):
    return {}
'''


def test_training_improves_s_ep_over_the_untrained_policy():
    base = LereConfig()
    sc = dataclasses.replace(base.scenario, n_uavs=2, n_ues=4, episode_length=20, se_window=5,
                             radio=dataclasses.replace(base.scenario.radio, realizations=8))
    mc = dataclasses.replace(base.maddpg, hidden=(64, 64), tau=0.01, gamma=0.9, warmup_steps=200, batch_size=64,
                             noise_std_start=0.6, noise_decay_episodes=200, buffer_size=20_000,
                             eval_every=10_000, checkpoint_every=10_000)
    cfg = dataclasses.replace(base, scenario=sc, maddpg=mc)
    result = train(cfg, SE_ONLY, motion="im", episodes=400, seed=0, progress=False, eval_seeds=(500,))
    untrained = MADDPG(result.agent.n_agents, result.agent.obs_dim, result.agent.action_dim, mc, seed=0)
    kwargs = dict(config=sc, motion="im", episodes=10, seed=500, realizations=16)
    trained_s = evaluate(result.agent.policy(), **kwargs)
    untrained_s = evaluate(untrained.policy(), **kwargs)
    # the same test layouts for both; require a clear margin, not noise
    assert trained_s.S_ep_mean > 1.2 * untrained_s.S_ep_mean, (trained_s.S_ep_mean, untrained_s.S_ep_mean)
    assert trained_s.S_ep_ci[0] > untrained_s.S_ep_mean
