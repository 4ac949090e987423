"""MADDPG learner pieces without the environment: stacked networks vs per-agent loops, clipping,
soft updates, replay buffer, noise, checkpoint state, and learning on toy multi-agent problems."""

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings, strategies as st
from torch import nn

from lere.config import MaddpgConfig
from lere.marl import MADDPG, Batch, GaussianNoise, ReplayBuffer, t_interval
from lere.marl.maddpg import batch_to_tensors
from lere.marl.networks import StackedMLP, clip_grad_norm_per_agent, soft_update_
from lere.marl.reference import LoopMADDPG

torch.set_num_threads(1)


def random_batch(rng, b, m, o, a):
    return Batch(obs=rng.normal(size=(b, m, o)).astype(np.float32),
                 actions=rng.uniform(-1, 1, (b, m, a)).astype(np.float32),
                 rewards=rng.normal(size=(b, m)).astype(np.float32),
                 next_obs=rng.normal(size=(b, m, o)).astype(np.float32))


def linear_layers(seq):
    return [layer for layer in seq if isinstance(layer, nn.Linear)]


# ------------------------------------------------------------------------------------------------
# networks
# ------------------------------------------------------------------------------------------------
def test_stacked_mlp_matches_hand_computed_per_agent_forward():
    torch.manual_seed(0)
    net = StackedMLP(3, (5, 2), (8, 6), 4, output_tanh=True)
    x1, x2 = torch.randn(3, 7, 5), torch.randn(3, 7, 2)
    out = net(x1, x2)
    for m in range(3):
        h = torch.cat([x1[m], x2[m]], dim=1)
        layers = net.agent_layers(m)
        for i, (w, b) in enumerate(layers):
            h = h @ w + b
            if i < len(layers) - 1:
                h = torch.relu(h)
        torch.testing.assert_close(out[m], torch.tanh(h), rtol=1e-5, atol=1e-6)


def test_shared_input_block_equals_per_agent_copies_and_agents_are_independent():
    torch.manual_seed(1)
    net = StackedMLP(4, (6, 3), (16,), 1, output_tanh=False)
    state, act = torch.randn(5, 6), torch.randn(4, 5, 3)
    shared = net(state, act)
    copied = net(state.unsqueeze(0).expand(4, -1, -1).contiguous(), act)
    torch.testing.assert_close(shared, copied)
    act2 = act.clone()
    act2[2] += 1.0                       # only agent 2's input changes
    out2 = net(state, act2)
    torch.testing.assert_close(out2[[0, 1, 3]], shared[[0, 1, 3]])
    assert not torch.allclose(out2[2], shared[2])


def test_stacked_mlp_rejects_bad_shapes_and_arguments():
    net = StackedMLP(2, 3, (4,), 1, output_tanh=False)
    with pytest.raises(ValueError, match="input block"):
        net(torch.zeros(3, 5, 3))
    with pytest.raises(ValueError, match="hidden"):
        StackedMLP(2, 3, (), 1, output_tanh=False)
    with pytest.raises(ValueError, match="n_agents"):
        StackedMLP(0, 3, (4,), 1, output_tanh=False)


def test_per_agent_clip_equals_torch_clip_per_agent():
    torch.manual_seed(2)
    params = [torch.randn(3, 4, 5, requires_grad=True), torch.randn(3, 1, 5, requires_grad=True)]
    scale = torch.tensor([0.1, 5.0, 50.0]).view(3, 1, 1)
    loss = sum((p * scale).pow(2).sum() for p in params)
    loss.backward()
    expected = []
    for m in range(3):
        gs = [p.grad[m].clone().requires_grad_(False) for p in params]
        holders = [torch.zeros_like(g, requires_grad=True) for g in gs]
        for h, g in zip(holders, gs):
            h.grad = g
        norm = nn.utils.clip_grad_norm_(holders, 1.0)
        expected.append((float(norm), [h.grad for h in holders]))
    norms = clip_grad_norm_per_agent(params, 1.0)
    for m in range(3):
        assert math.isclose(float(norms[m]), expected[m][0], rel_tol=1e-5)
        for p, g in zip(params, expected[m][1]):
            torch.testing.assert_close(p.grad[m], g)
    # the small-gradient agent is left alone, the others end at norm 1
    after = torch.stack([p.grad.pow(2).reshape(3, -1).sum(1) for p in params]).sum(0).sqrt()
    assert after[0] < 1.0 and math.isclose(float(after[1]), 1.0, rel_tol=1e-4)


def test_soft_update_closed_form():
    a = StackedMLP(2, 3, (4,), 2, output_tanh=True)
    b = StackedMLP(2, 3, (4,), 2, output_tanh=True)
    before = [p.detach().clone() for p in a.parameters()]
    for _ in range(3):
        soft_update_(a, b, 0.1)
    for pa, p0, pb in zip(a.parameters(), before, b.parameters()):
        # three steps: t3 = 0.9^3 t0 + (1 - 0.9^3) s
        torch.testing.assert_close(pa, 0.9 ** 3 * p0 + (1 - 0.9 ** 3) * pb)


# ------------------------------------------------------------------------------------------------
# stacked update == per-agent loop
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("grad_clip", [1e-2, 10.0])
def test_stacked_update_equals_per_agent_loop(grad_clip):
    m, o, a = 3, 7, 4
    cfg = MaddpgConfig(hidden=(32, 16), grad_clip=grad_clip, tau=0.05, gamma=0.9, reward_scale=0.5)
    stacked = MADDPG(m, o, a, cfg, seed=5)
    loop = LoopMADDPG(stacked)
    rng = np.random.default_rng(0)
    for _ in range(4):
        batch = batch_to_tensors(random_batch(rng, 16, m, o, a), stacked.device)
        stacked.update(batch)
        loop.update(batch)
    pairs = [(stacked.actor, loop.actors), (stacked.critic, loop.critics),
             (stacked.actor_target, loop.actor_targets), (stacked.critic_target, loop.critic_targets)]
    for net, seqs in pairs:
        for i in range(m):
            for (w, b), lin in zip(net.agent_layers(i), linear_layers(seqs[i])):
                torch.testing.assert_close(w.t(), lin.weight, rtol=1e-4, atol=2e-6)
                torch.testing.assert_close(b, lin.bias, rtol=1e-4, atol=2e-6)
    # and the update really moved the weights (the comparison is not between two untouched copies)
    fresh = MADDPG(m, o, a, cfg, seed=5)
    assert not torch.allclose(fresh.actor.weights[0], stacked.actor.weights[0])


# ------------------------------------------------------------------------------------------------
# replay buffer
# ------------------------------------------------------------------------------------------------
@settings(max_examples=30, deadline=None)
@given(capacity=st.integers(1, 12), n=st.integers(0, 40))
def test_replay_ring_keeps_the_last_capacity_transitions(capacity, n):
    buf = ReplayBuffer(capacity, 2, 3, 2, rng=np.random.default_rng(0))
    for i in range(n):
        buf.add(np.full((2, 3), i), np.zeros((2, 2)), np.full(2, i), np.full((2, 3), i + 1))
    assert len(buf) == min(n, capacity)
    stored = sorted(buf.data["rewards"][: len(buf), 0].tolist())
    assert stored == [float(i) for i in range(max(0, n - capacity), n)]
    if n:
        batch = buf.sample(5)
        assert batch.obs.shape == (5, 2, 3) and batch.actions.shape == (5, 2, 2) and batch.rewards.shape == (5, 2)
        # next_obs is the obs that followed (stored as one transition, never mixed)
        np.testing.assert_array_equal(batch.next_obs, batch.obs + 1)


def test_replay_state_roundtrip_reproduces_future_samples():
    rng = np.random.default_rng(3)
    a = ReplayBuffer(50, 2, 3, 2, rng=np.random.default_rng(1))
    for _ in range(30):
        a.add(rng.normal(size=(2, 3)), rng.uniform(-1, 1, (2, 2)), rng.normal(size=2), rng.normal(size=(2, 3)))
    b = ReplayBuffer(50, 2, 3, 2, rng=np.random.default_rng(99))
    b.load_state_dict(a.state_dict())
    for _ in range(3):
        sa, sb = a.sample(8), b.sample(8)
        np.testing.assert_array_equal(sa.obs, sb.obs)
        np.testing.assert_array_equal(sa.rewards, sb.rewards)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(40, 2, 3, 2, rng=np.random.default_rng(0)).load_state_dict(a.state_dict())
    with pytest.raises(ValueError, match="no data"):
        b.load_state_dict(a.state_dict(include_data=False))


def test_replay_rejects_bad_input():
    buf = ReplayBuffer(5, 2, 3, 2, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="empty"):
        buf.sample(1)
    with pytest.raises(ValueError, match="obs must have shape"):
        buf.add(np.zeros((3, 3)), np.zeros((2, 2)), np.zeros(2), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="rewards contains non-finite"):
        buf.add(np.zeros((2, 3)), np.zeros((2, 2)), np.array([0.0, np.nan]), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(0, 2, 3, 2, rng=np.random.default_rng(0))


# ------------------------------------------------------------------------------------------------
# noise
# ------------------------------------------------------------------------------------------------
def test_noise_schedule_and_statistics():
    noise = GaussianNoise(0.3, 0.05, 100, rng=np.random.default_rng(0))
    assert noise.std(0) == pytest.approx(0.3)
    assert noise.std(50) == pytest.approx(0.175)
    assert noise.std(100) == pytest.approx(0.05) and noise.std(10_000) == pytest.approx(0.05)
    draws = noise.perturb(np.zeros((20_000, 3)), 100)
    assert abs(draws.std() - 0.05) < 0.002 and abs(draws.mean()) < 0.002
    edge = noise.perturb(np.ones((1000, 3)), 0)
    assert edge.max() <= 1.0 and edge.min() >= -1.0
    u = noise.uniform((10_000,))
    assert u.min() >= -1 and u.max() <= 1 and abs(u.mean()) < 0.03
    with pytest.raises(ValueError, match="decay_episodes"):
        GaussianNoise(0.3, 0.05, 0, rng=np.random.default_rng(0))


# ------------------------------------------------------------------------------------------------
# learner API
# ------------------------------------------------------------------------------------------------
def test_act_shapes_ranges_and_determinism():
    cfg = MaddpgConfig(hidden=(16, 16))
    ag = MADDPG(4, 6, 5, cfg, seed=1)
    obs = np.random.default_rng(0).normal(size=(4, 6))
    a = ag.act(obs)
    assert a.shape == (4, 5) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)
    np.testing.assert_array_equal(a, MADDPG(4, 6, 5, cfg, seed=1).act(obs))
    assert not np.allclose(a, MADDPG(4, 6, 5, cfg, seed=2).act(obs))
    noisy = ag.act(obs, explore=True)
    assert np.all(np.abs(noisy) <= 1) and not np.allclose(noisy, a)
    with pytest.raises(ValueError, match="obs must have shape"):
        ag.act(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="config"):
        MADDPG(4, 6, 5, config={"hidden": (8,)})


def test_state_dict_roundtrip_continues_identically():
    cfg = MaddpgConfig(hidden=(16, 16))
    rng = np.random.default_rng(0)
    batches = [random_batch(rng, 8, 2, 4, 3) for _ in range(4)]
    a = MADDPG(2, 4, 3, cfg, seed=0)
    for bt in batches[:2]:
        a.update(bt)
    b = MADDPG(2, 4, 3, cfg, seed=7)
    b.load_state_dict(a.state_dict())
    for bt in batches[2:]:
        la, lb = a.update(bt), b.update(bt)
        assert la == lb
    obs = rng.normal(size=(2, 4))
    np.testing.assert_array_equal(a.act(obs, explore=True), b.act(obs, explore=True))
    with pytest.raises(ValueError, match="dims"):
        MADDPG(3, 4, 3, cfg).load_state_dict(a.state_dict())


def test_learns_a_per_agent_contextual_bandit():
    """gamma = 0 and r_m = -||a_m - W_m o_m||^2 with a different W_m per agent: each actor must learn its
    own map (no sharing) through its critic's action gradient."""
    m, o, a = 3, 4, 2
    cfg = MaddpgConfig(hidden=(64, 64), gamma=0.0, tau=0.05, lr_actor=1e-3, lr_critic=3e-3, grad_clip=10.0)
    ag = MADDPG(m, o, a, cfg, seed=0)
    rng = np.random.default_rng(1)
    w = rng.uniform(-0.4, 0.4, size=(m, a, o))

    def rewards(obs, act):
        target = np.einsum("mao,bmo->bma", w, obs)
        return -((act - target) ** 2).sum(axis=2)

    def policy_error():
        test = rng.normal(size=(256, m, o)).astype(np.float32)
        acts = np.stack([ag.act(x) for x in test])
        return float(np.mean(-rewards(test, acts)))

    before = policy_error()
    for _ in range(1500):
        obs = rng.normal(size=(64, m, o)).astype(np.float32)
        act = rng.uniform(-1, 1, size=(64, m, a)).astype(np.float32)
        ag.update(Batch(obs=obs, actions=act, rewards=rewards(obs, act).astype(np.float32),
                        next_obs=obs))
    after = policy_error()
    assert after < 0.25 * before, (before, after)


def test_t_interval_closed_form():
    lo, hi = t_interval([0.0, 2.0])
    # n = 2: mean 1, s = sqrt(2), half width t_{0.975,1} s / sqrt(2) = 12.7062
    assert lo == pytest.approx(1 - 12.7062047, rel=1e-6) and hi == pytest.approx(1 + 12.7062047, rel=1e-6)
    assert all(math.isnan(v) for v in t_interval([3.0]))
    with pytest.raises(ValueError, match="level"):
        t_interval([1.0, 2.0], level=1.5)


def test_learns_a_toy_multi_agent_navigation_task():
    """Two agents on [-1, 1]^2, each rewarded by minus its distance to its own goal, 20 slots, gamma 0.9:
    a deterministic toy Markov game (not a bandit: the reward comes after moving). After 50 episodes
    the greedy policy's return on fixed test layouts must beat the untrained one by a wide margin."""
    m, steps = 2, 20
    cfg = MaddpgConfig(hidden=(64, 64), gamma=0.9, tau=0.01, batch_size=64, noise_decay_episodes=50)
    ag = MADDPG(m, 4, 2, cfg, seed=0)
    buf = ReplayBuffer(5_000, m, 4, 2, rng=np.random.default_rng(1))
    rng = np.random.default_rng(0)

    def episode(layout_rng, explore):
        p, g = layout_rng.uniform(-1, 1, (m, 2)), layout_rng.uniform(-1, 1, (m, 2))
        obs, total = np.concatenate([p, g - p], 1), 0.0
        for _ in range(steps):
            act = (ag.noise.uniform((m, 2)) if len(buf) < 200 else ag.act(obs, explore=True)) if explore \
                else ag.act(obs)
            p = np.clip(p + 0.15 * act, -1, 1)
            r = -np.linalg.norm(p - g, axis=1)
            nxt = np.concatenate([p, g - p], 1)
            if explore:
                buf.add(obs, act, r, nxt)
                if len(buf) >= 200:
                    ag.update(buf.sample(64))
            obs, total = nxt, total + r.mean()
        return total

    def test_return():
        return np.mean([episode(np.random.default_rng(100 + i), explore=False) for i in range(20)])

    before = test_return()
    for e in range(50):
        ag.episode = e
        episode(rng, explore=True)
    after = test_return()
    assert after > 0.6 * before, (before, after)   # returns are negative: closer to 0 is better
