"""MADDPG benchmark: one update of each learner and end-to-end FM training throughput of each.

    python benchmarks/bench_marl.py            # = lere bench marl
    python benchmarks/bench_marl.py --quick

Single-threaded (torch.set_num_threads(1)), M = 4 agents, K = 10 UEs, hidden 256x256, the
environment's observation width. The paper's learner (MaddpgConfig.paper_maddpg(): batch 128, an update
every slot): the median time of one update of the stacked implementation (lere.marl.MADDPG) against
the plain per-agent loop (lere.marl.reference) on the same batches. The shared learner (the default:
batch 256, an update every 4 slots): one critic+actor update pair. Then a few FM training episodes
with each learner (and the default at hidden 128x128 with an update every 8 slots, "shared-fast"),
reporting env steps per CPU second once every learner updates, and the ratios against the paper's;
the shared learner's episodes stepped together in one batched env (``num_envs``) against one by one;
and what a paper-scale run costs on one core.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np
import torch


def time_updates(fn, batches, reps: int) -> tuple[float, float]:
    """Median wall and CPU seconds of ``fn(batch)`` over ``reps`` calls (after two warm-up calls).

    On a shared machine the wall time includes waiting for a core; the CPU time of this
    single-threaded process is what the update itself costs."""
    fn(batches[0])
    fn(batches[1])
    wall, cpu = [], []
    for i in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        fn(batches[i % len(batches)])
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions and episodes")
    args = parser.parse_args()
    torch.set_num_threads(1)

    from lere.config import LereConfig, MaddpgConfig
    from lere.env import observation_dim
    from lere.marl import MADDPG, SharedMADDPG, train
    from lere.marl.reference import LoopMADDPG

    base = LereConfig()
    paper_cfg = dataclasses.replace(base, maddpg=MaddpgConfig.paper_maddpg())
    sc, mc = base.scenario, paper_cfg.maddpg
    m, o, a, b = sc.n_uavs, observation_dim(sc), 3 + sc.n_ues, mc.batch_size
    reps = 20 if args.quick else 100
    stacked = MADDPG(m, o, a, mc, seed=0)
    loop = LoopMADDPG(stacked)
    batches = _batches(m, o, a, b)
    (w_stacked, c_stacked), (w_loop, c_loop) = time_updates(stacked.update, batches, reps), \
        time_updates(loop.update, batches, reps)
    print(f"Paper MADDPG update (M={m}, O={o}, A={a}, batch {b}, hidden {list(mc.hidden)}, 1 thread, median of {reps}):")
    print(f"  {'':18s} {'wall':>9s} {'CPU':>9s}")
    print(f"  stacked (baddbmm)  {w_stacked * 1e3:6.2f} ms {c_stacked * 1e3:6.2f} ms")
    print(f"  per-agent loop     {w_loop * 1e3:6.2f} ms {c_loop * 1e3:6.2f} ms")
    print(f"  speed-up           {w_loop / w_stacked:6.2f} x  {c_loop / c_stacked:6.2f} x")

    sh = base.maddpg
    # real observations: the prior reads the observation's geometry, which random numbers would not have
    shared_batches = _env_batches(sc, sh.batch_size)
    per_step_paper = c_stacked / mc.update_every
    for prior in ("lloyd-ppa", "kmeans-ppa"):
        shared = SharedMADDPG(sc, dataclasses.replace(sh, shared=dataclasses.replace(sh.shared, prior=prior)),
                              seed=0)
        w_pair, c_pair = time_updates(lambda bt: (shared.update(bt), shared.update(bt)), shared_batches, reps // 2)
        print(f"Shared learner update pair, {prior} prior (critic twice, actor once: policy_delay "
              f"{sh.shared.policy_delay}; batch {sh.batch_size} x {m} agents, hidden {list(sh.hidden)}): "
              f"{w_pair * 1e3:.2f} ms wall, {c_pair * 1e3:.2f} ms CPU")
        if prior == sh.shared.prior:
            per_step_shared = c_pair / 2 / sh.update_every
    print(f"  update cost per env step: paper {per_step_paper * 1e3:.2f} ms (every {mc.update_every}), shared "
          f"({sh.shared.prior}) {per_step_shared * 1e3:.2f} ms (every {sh.update_every}); ratio "
          f"{per_step_paper / per_step_shared:.2f} x")

    # Steady state: every learner starts updating once a batch is stored (at most 256 steps, inside episode 3);
    # the CPU time of the episodes after that, between the trainer's per-episode callbacks, is the throughput.
    episodes, measured = (6, 2) if args.quick else (8, 4)
    rates, totals, bench_cfgs = {}, {}, {}
    # the default at a quarter of its update arithmetic per transition (docs/results/learner/fast.toml: S_ep
    # within noise of the default's on the held-out layouts)
    fast_cfg = dataclasses.replace(base, maddpg=dataclasses.replace(base.maddpg, hidden=(128, 128), update_every=8))
    for label, cfg in (("paper", paper_cfg), ("shared", base), ("shared-fast", fast_cfg)):
        warmup = cfg.maddpg.batch_size  # updates start as soon as a batch is in the buffer
        bench_cfgs[label] = bench_cfg = dataclasses.replace(cfg, maddpg=dataclasses.replace(
            cfg.maddpg, warmup_steps=warmup, eval_every=10_000, checkpoint_every=10_000, eval_episodes=1))
        marks: list[float] = []
        c0 = time.process_time()
        result = train(bench_cfg, "lere_opt", motion="fm", episodes=episodes, seed=0, progress=False,
                       eval_seeds=(10_000,), callback=lambda row: marks.append(time.process_time()))
        totals[label] = (time.process_time() - c0) / result.env_steps
        # marks[i] follows episode i + 1; the last one also follows the final evaluation
        rates[label] = (marks[-2] - marks[-2 - measured]) / (measured * sc.episode_length)
        print(f"End-to-end FM training, {label} learner (hidden {list(cfg.maddpg.hidden)}, an update every "
              f"{cfg.maddpg.update_every} slot(s), batch {cfg.maddpg.batch_size}, lere_opt, 1 thread): "
              f"{1.0 / rates[label]:.1f} env steps per CPU second over episodes {episodes - measured} to "
              f"{episodes - 1} (updates included)")
    print(f"  throughput against the paper learner: shared {rates['paper'] / rates['shared']:.2f} x, shared-fast "
          f"{rates['paper'] / rates['shared-fast']:.2f} x")
    # the same training with the episodes stepped together (maddpg.num_envs): same transitions, same updates;
    # whole runs compared (a group's episodes end together), set-up and the final evaluation included in both
    shared_cfg = bench_cfgs["shared"]
    vec_cfg = dataclasses.replace(shared_cfg, maddpg=dataclasses.replace(shared_cfg.maddpg, num_envs=episodes))
    c0 = time.process_time()
    result = train(vec_cfg, "lere_opt", motion="fm", episodes=episodes, seed=0, progress=False, eval_seeds=(10_000,))
    vec_rate = (time.process_time() - c0) / result.env_steps
    print(f"End-to-end FM training, shared learner, the {episodes} episodes in one batched env (num_envs = "
          f"{episodes}), whole run: {1.0 / vec_rate:.1f} env steps per CPU second, against "
          f"{1.0 / totals['shared']:.1f} one by one: {totals['shared'] / vec_rate:.2f} x")
    env_cpu = _env_step_cpu(sc, 20 if args.quick else 60)
    paper_steps = 2_000 * sc.episode_length
    print(f"  FM env step {env_cpu * 1e3:.1f} ms CPU; one core trains the paper learner's 2000-episode preset in about "
          f"{paper_steps * (env_cpu + per_step_paper) / 3600.0:.1f} h and 2000 episodes of the shared learner in "
          f"{paper_steps * (env_cpu + per_step_shared) / 3600.0:.1f} h (periodic evaluations add to both)")


def _batches(m: int, o: int, a: int, b: int) -> list[dict[str, torch.Tensor]]:
    from lere.marl import Batch
    from lere.marl.maddpg import batch_to_tensors

    rng = np.random.default_rng(0)
    return [batch_to_tensors(Batch(obs=rng.normal(size=(b, m, o)).astype(np.float32),
                                   actions=rng.uniform(-1, 1, (b, m, a)).astype(np.float32),
                                   rewards=rng.normal(size=(b, m)).astype(np.float32),
                                   next_obs=rng.normal(size=(b, m, o)).astype(np.float32)), torch.device("cpu"))
            for _ in range(8)]


def _env_batches(sc, b: int) -> list:
    from lere.env import UavCellFreeEnv
    from lere.marl import ReplayBuffer
    from lere.rewards import get_reward

    env = UavCellFreeEnv(sc, motion="im", reward=get_reward("lere_opt"))
    buffer = ReplayBuffer(4 * b, env.n_agents, env.obs_dim, env.action_dim, rng=np.random.default_rng(0))
    rng = np.random.default_rng(1)
    obs = env.reset_arrays(seed=0)
    while len(buffer) < 2 * b:
        action = rng.uniform(-1, 1, (env.n_agents, env.action_dim))
        nxt, r, done, _ = env.step_arrays(action)
        buffer.add(obs, action, r, nxt)
        obs = env.reset_arrays() if done else nxt
    return [buffer.sample(b) for _ in range(8)]


def _env_step_cpu(sc, n: int) -> float:
    from lere.env import UavCellFreeEnv
    from lere.rewards import get_reward

    env = UavCellFreeEnv(sc, motion="fm", reward=get_reward("lere_opt"))
    env.reset_arrays(seed=0)
    rng = np.random.default_rng(1)
    c0 = time.process_time()
    for _ in range(n):
        if env.step_arrays(rng.uniform(-1, 1, (env.n_agents, env.action_dim)))[2]:
            env.reset_arrays()
    return (time.process_time() - c0) / n


if __name__ == "__main__":
    main()
