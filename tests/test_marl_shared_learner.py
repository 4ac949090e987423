"""The shared learner: its observation prior against the env-side Lloyd-PPA rule, its update against a
plain per-agent loop, and its noise, state and configuration."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
import torch

from lere.baselines import LloydPPA, lloyd_targets, make_policy, ppa_power
from lere.config import PAPER_MADDPG, ConfigError, LereConfig, MaddpgConfig, RadioParams, ScenarioConfig, SharedConfig
from lere.env import UavCellFreeEnv
from lere.env.actions import power_to_action
from lere.marl import apply_preset
from lere.marl.learner import make_learner
from lere.marl.maddpg import MADDPG
from lere.marl.noise import OUNoise
from lere.marl.prior import ObservationPrior
from lere.marl.replay import Batch, ReplayBuffer
from lere.marl.shared_learner import PRIOR_CLIP, SharedMADDPG

SMALL = ScenarioConfig(n_uavs=3, n_ues=5, episode_length=6, se_window=2,
                       radio=RadioParams(realizations=8, eval_realizations=8))
TINY = MaddpgConfig(hidden=(16, 16), batch_size=8, warmup_steps=0, buffer_size=500)


def _trajectory(scenario: ScenarioConfig, seed: int, steps: int, policy=None):
    """(observations, env snapshots) along an FM episode driven by ``policy`` (random when None)."""
    env = UavCellFreeEnv(scenario, motion="fm")
    obs = env.reset_arrays(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        out.append((obs, env.uav_positions, env.ue_positions.copy(), env.beta.copy(), env.ue_order.copy()))
        action = rng.uniform(-1, 1, (env.n_agents, env.action_dim)) if policy is None else policy.act(obs, env)
        obs, *_ = env.step_arrays(action)
    return env, out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_prior_equals_env_side_lloyd_ppa(seed):
    # The observation prior (torch, from o_m alone) and LloydPPA (numpy, from the env's true positions)
    # are two computations of the same rule.
    sc = ScenarioConfig()
    prior = ObservationPrior(sc, 0.25)
    env, steps = _trajectory(sc, seed, 8)
    policy = LloydPPA(altitude_fraction=0.25)
    for obs, q, ue, beta, order in steps:
        env_like = type("Snap", (), {"config": sc, "uav_positions": q, "ue_positions": ue, "beta": beta,
                                     "ue_order": order})()
        expected = policy.act(obs, env_like)
        got = prior.action(torch.as_tensor(obs, dtype=torch.float64)).numpy()
        np.testing.assert_allclose(got, expected, atol=1e-4)


def test_prior_power_is_ppa_through_the_power_mapping():
    sc = ScenarioConfig()
    prior = ObservationPrior(sc, 0.0)
    _, steps = _trajectory(sc, 5, 3)
    for obs, _, _, beta, order in steps:
        expected = power_to_action(ppa_power(beta), sc, order)
        got = prior.action(torch.as_tensor(obs, dtype=torch.float64)).numpy()[:, 3:]
        np.testing.assert_allclose(got, expected, atol=1e-4)


def test_assignment_is_the_voronoi_partition():
    sc = ScenarioConfig()
    prior = ObservationPrior(sc, 0.25)
    _, steps = _trajectory(sc, 7, 6)
    for obs, q, ue, _, order in steps:
        feats = prior.assignment(torch.as_tensor(obs, dtype=torch.float64)).numpy()
        dist = np.linalg.norm(ue[None] - q[:, None], axis=2)
        owner = dist.argmin(axis=0)
        mine = np.take_along_axis(feats[:, :-1], np.argsort(order, axis=1), axis=1)   # back to UE index order
        np.testing.assert_array_equal(mine.argmax(axis=0), owner)
        np.testing.assert_array_equal(mine.sum(axis=0), np.ones(sc.n_ues))             # no ties in general position
        np.testing.assert_allclose(feats[:, -1], mine.mean(axis=1))
        assert feats[:, -1].sum() == pytest.approx(1.0)


def test_lloyd_rule_reaches_a_centroidal_voronoi_configuration_under_im():
    sc = ScenarioConfig()
    env = UavCellFreeEnv(sc, motion="im")
    obs = env.reset_arrays(seed=11)
    policy = make_policy("lloyd-ppa")
    for _ in range(sc.episode_length):
        obs, *_ = env.step_arrays(policy.act(obs, env))
    q = env.uav_positions
    # at the fixed point every UAV sits on its own cell's centroid, at the common altitude
    np.testing.assert_allclose(lloyd_targets(q, env.ue_positions, q[0, 2]), q, atol=1e-6)
    assert q[:, 2] == pytest.approx(50.0 + 0.25 * 150.0)


def test_untrained_shared_actor_is_its_prior():
    sc = ScenarioConfig()
    agent = SharedMADDPG(sc, MaddpgConfig(), seed=0)
    config = MaddpgConfig()
    prior = ObservationPrior(sc, config.shared.prior_altitude, config.shared.prior, config.shared.prior_altitudes)
    _, steps = _trajectory(sc, 2, 3)
    for obs, *_ in steps:
        expected = np.clip(prior.action(torch.as_tensor(obs)).numpy(), -PRIOR_CLIP, PRIOR_CLIP)
        np.testing.assert_allclose(agent.act(obs), expected, atol=0.02)   # output layer starts at ~1e-3


def _reference_update(agent: SharedMADDPG, batch: Batch) -> None:
    """One critic and actor step written as a plain loop over agents and their neighbours."""
    cfg = agent.config
    obs, actions = torch.as_tensor(batch.obs), torch.as_tensor(batch.actions)
    rewards, next_obs = torch.as_tensor(batch.rewards), torch.as_tensor(batch.next_obs)
    b, m, _ = obs.shape
    pos = dict(agent.prior.blocks)["position"]
    vel = dict(agent.prior.blocks)["velocity"]

    def actor_in(o):
        p = agent.prior.action(o)
        return torch.cat([o, agent.prior.assignment(o), p]), torch.atanh(torch.clamp(p, -PRIOR_CLIP, PRIOR_CLIP))

    def pi(net, o):
        x, z = actor_in(o)
        r = net(x.reshape(1, 1, -1))[0, 0]
        return torch.tanh(z + r), r, x

    def critic_in(x, own, o_all, a_all, mm):
        others = [torch.cat([o_all[i, pos], o_all[i, vel], a_all[i, :3]]) for i in range(m) if i != mm]
        return torch.cat([x, own, *others])

    rows_q, rows_y, rows_pi, residuals = [], [], [], []
    for j in range(b):
        next_acts = torch.stack([pi(agent.actor_target, next_obs[j, i])[0] for i in range(m)])
        for mm in range(m):
            x, _ = actor_in(obs[j, mm])
            nx, _ = actor_in(next_obs[j, mm])
            with torch.no_grad():
                qn = agent.critic_target(critic_in(nx, next_acts[mm], next_obs[j], next_acts, mm).reshape(1, -1))
                rows_y.append(rewards[j, mm] + cfg.gamma * qn.min(dim=0).values[0, 0])
            rows_q.append(agent.critic(critic_in(x, actions[j, mm], obs[j], actions[j], mm).reshape(1, -1))[:, 0, 0])
            a_new, r, _ = pi(agent.actor, obs[j, mm])
            residuals.append(r)
            rows_pi.append((x, a_new, mm, j))
    q, y = torch.stack(rows_q), torch.stack(rows_y)
    agent.critic_opt.zero_grad()
    (q - y[:, None]).pow(2).mean(dim=0).sum().backward()
    agent.critic_opt.step()
    q_pi = torch.stack([agent.critic(critic_in(x, a, obs[j], actions[j], mm).reshape(1, -1))[0, 0, 0]
                        for x, a, mm, j in rows_pi])
    loss = -q_pi.mean() / q_pi.detach().abs().mean() + cfg.shared.anchor_weight * torch.stack(residuals).pow(2).mean()
    agent.actor_opt.zero_grad()
    grads = torch.autograd.grad(loss, list(agent.actor.parameters()))
    for p, g in zip(agent.actor.parameters(), grads):
        p.grad = g
    agent.actor_opt.step()


@pytest.mark.parametrize("prior", ["lloyd-ppa", "kmeans-ppa"])
def test_shared_update_equals_a_per_agent_loop(prior):
    # the reference computes each agent's prior from its own observation; the update clusters the
    # K-means prior once per time step (joint minibatch path)
    cfg = MaddpgConfig(hidden=(16, 16), batch_size=5, grad_clip=1e9, tau=0.5,
                       shared=SharedConfig(policy_delay=1, target_noise_std=0.0, prior=prior))
    agent = SharedMADDPG(SMALL, cfg, seed=3)
    ref = copy.deepcopy(agent)
    _, steps = _trajectory(SMALL, 4, 6)
    obs = np.stack([s[0] for s in steps[:5]])
    nxt = np.stack([s[0] for s in steps[1:6]])
    rng = np.random.default_rng(0)
    batch = Batch(obs=obs, actions=rng.uniform(-1, 1, (5, 3, 8)).astype(np.float32),
                  rewards=rng.normal(size=(5, 3)).astype(np.float32), next_obs=nxt)
    agent.update(batch)
    _reference_update(ref, batch)
    for a, b in zip(agent.critic.parameters(), ref.critic.parameters()):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4)
    for a, b in zip(agent.actor.parameters(), ref.actor.parameters()):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4)


def test_policy_delay_and_twin_critics():
    agent = SharedMADDPG(SMALL, TINY, seed=0)
    assert agent.critic.n_agents == 2
    buf = ReplayBuffer(100, 3, agent.obs_dim, agent.action_dim, rng=np.random.default_rng(0))
    _, steps = _trajectory(SMALL, 1, 6)
    for (o, *_), (n, *_) in zip(steps[:-1], steps[1:]):
        buf.add(o, np.zeros((3, 8)), np.ones(3), n)
    actor_before = copy.deepcopy(agent.actor.state_dict())
    first = agent.update(buf.sample(4))
    assert "actor_loss" not in first                       # critic only on odd updates (policy_delay 2)
    for k, v in agent.actor.state_dict().items():
        torch.testing.assert_close(v, actor_before[k])
    second = agent.update(buf.sample(4))
    assert "actor_loss" in second and second["residual_rms"] >= 0.0
    single = SharedMADDPG(SMALL, MaddpgConfig(hidden=(16, 16), shared=SharedConfig(twin_critics=False)), seed=0)
    assert single.critic.n_agents == 1


def test_critic_prefit_holds_the_actor_and_tracks_the_critic_target():
    # 3 critic-only updates: the actor and its target stay put, the critic target follows the critic by the
    # soft-update law theta' <- tau theta + (1 - tau) theta'; the 4th update (even, policy_delay 2) is an actor step
    cfg = dataclasses.replace(TINY, tau=0.3, shared=SharedConfig(critic_prefit_updates=3))
    agent = SharedMADDPG(SMALL, cfg, seed=0)
    buf = ReplayBuffer(100, 3, agent.obs_dim, agent.action_dim, rng=np.random.default_rng(0))
    _, steps = _trajectory(SMALL, 1, 6)
    for (o, *_), (n, *_) in zip(steps[:-1], steps[1:]):
        buf.add(o, np.zeros((3, 8)), np.ones(3), n)
    actor, actor_target = copy.deepcopy(agent.actor.state_dict()), copy.deepcopy(agent.actor_target.state_dict())
    for _ in range(3):
        target = [t.detach().clone() for t in agent.critic_target.parameters()]
        assert "actor_loss" not in agent.update(buf.sample(4))
        for new, old, live in zip(agent.critic_target.parameters(), target, agent.critic.parameters()):
            torch.testing.assert_close(new, 0.3 * live + 0.7 * old)
    for k, v in agent.actor.state_dict().items():
        torch.testing.assert_close(v, actor[k])
        torch.testing.assert_close(agent.actor_target.state_dict()[k], actor_target[k])
    assert "actor_loss" in agent.update(buf.sample(4))
    with pytest.raises(ConfigError, match="critic_prefit_updates"):
        SharedConfig(critic_prefit_updates=-1)


def test_state_round_trip_and_learner_mismatch():
    a = SharedMADDPG(SMALL, TINY, seed=1)
    obs = _trajectory(SMALL, 0, 1)[1][0][0]
    a.act(obs, explore=True)
    b = SharedMADDPG(SMALL, TINY, seed=9)
    b.load_state_dict(a.state_dict())
    np.testing.assert_array_equal(a.act(obs, explore=True), b.act(obs, explore=True))   # noise state too
    paper = MADDPG(3, a.obs_dim, a.action_dim, MaddpgConfig.paper_maddpg(hidden=(16, 16)))
    with pytest.raises(ValueError, match="learner"):
        paper.load_state_dict(a.state_dict())
    with pytest.raises(ValueError, match="learner"):
        a.load_state_dict(paper.state_dict())


def test_ou_noise_stationary_std_correlation_and_restart():
    noise = OUNoise(0.3, 0.3, 1, theta=0.2, rng=np.random.default_rng(0))
    zeros = np.zeros((1, 4000), dtype=np.float32)
    xs = np.stack([noise.perturb(zeros, episode=0)[0] for _ in range(300)])     # clip at +-1 is ~3 std away
    assert xs[100:].std() == pytest.approx(0.3, rel=0.1)
    lag1 = np.corrcoef(xs[100:-1].ravel(), xs[101:].ravel())[0, 1]
    assert lag1 == pytest.approx(0.8, abs=0.03)                                    # 1 - theta
    first_of_next = noise.perturb(zeros, episode=1)
    assert first_of_next.std() == pytest.approx(0.3 * np.sqrt(1 - 0.8 ** 2), rel=0.1)


def test_learner_factory_and_configs():
    assert isinstance(make_learner(SMALL, TINY), SharedMADDPG)
    assert isinstance(make_learner(SMALL, MaddpgConfig.paper_maddpg(hidden=(16, 16))), MADDPG)
    paper = MaddpgConfig.paper_maddpg()
    assert (paper.learner, paper.gamma, paper.tau, paper.batch_size, paper.buffer_size, paper.update_every) == \
        ("paper", 0.99, 0.001, 128, 50_000, 1)
    cfg = apply_preset(LereConfig(), "paper")
    scheduled = {"warmup_steps", "noise_decay_episodes"}                 # the preset's own budget
    assert all(getattr(cfg.maddpg, k) == v for k, v in PAPER_MADDPG.items() if k not in scheduled)
    assert apply_preset(LereConfig(), "quick").maddpg.learner == "shared"
    with pytest.raises(ConfigError, match="prior_altitude"):
        SharedConfig(prior_altitude=1.5)
    with pytest.raises(ConfigError, match="noise"):
        MaddpgConfig(noise="pink")


def test_paired_difference_and_comparison_table():
    from lere.experiments.compare import markdown, paired_difference

    d = paired_difference([3.0, 4.0, 5.0], [2.0, 2.5, 4.0])
    assert d["mean"] == pytest.approx(1.1666666, rel=1e-6) and d["pairs"] == 3
    lo, hi = d["ci95"]
    assert lo < d["mean"] < hi
    with pytest.raises(ValueError, match="paired"):
        paired_difference([1.0, 2.0], [1.0])
    table = markdown({"motion": "fm", "reference": "kmeans-ppa", "rows": [
        {"policy": "kmeans-ppa", "training_seeds": 0, "S_ep": 5.0, "S_ep_ci95": [4.5, 5.5], "PER_ep": 0.1,
         "stacked_fraction": 0.0, "closest_pair_median": 300.0, "per_seed_S_ep": None,
         "diff_vs_kmeans-ppa": {"mean": 0.0, "ci95": [0.0, 0.0]}}]})
    assert "| kmeans-ppa | 0 | 5.00 [4.50, 5.50]" in table and "+0.00 [0.00, 0.00]" in table


def test_comparison_plot_is_written(tmp_path):
    from lere.experiments.compare import plot

    result = {"motion": "fm", "reference": "a", "seeds": [1, 2, 3],
              "per_layout_S_ep": {"a": [3.0, 5.0, 4.0], "b": [3.5, 4.5, 4.2]}}
    plot(result, tmp_path / "c.png")
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
