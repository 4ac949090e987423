"""MADDPG benchmark: one update (stacked vs per-agent loop) and end-to-end FM training throughput.

    python benchmarks/bench_marl.py            # = lere bench marl
    python benchmarks/bench_marl.py --quick

Single-threaded (torch.set_num_threads(1)), paper sizes: M = 4 agents, K = 10 UEs, hidden 256x256,
batch 128, the environment's observation width. Prints the median time of one update for the
stacked implementation (lere.marl.MADDPG) and the plain per-agent loop (lere.marl.reference) on the
same batches, their ratio, then trains a few FM episodes (updates every slot after a short warm-up)
and reports env steps per second including updates, and what a paper-scale run costs on one core.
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

    from lere.config import LereConfig
    from lere.env import observation_dim
    from lere.marl import MADDPG, Batch, train
    from lere.marl.maddpg import batch_to_tensors
    from lere.marl.reference import LoopMADDPG
    from lere.env import UavCellFreeEnv
    from lere.rewards import get_reward

    cfg = LereConfig()
    sc, mc = cfg.scenario, cfg.maddpg
    m, o, a, b = sc.n_uavs, observation_dim(sc), 3 + sc.n_ues, mc.batch_size
    reps = 20 if args.quick else 100
    rng = np.random.default_rng(0)
    batches = [batch_to_tensors(Batch(obs=rng.normal(size=(b, m, o)).astype(np.float32),
                                      actions=rng.uniform(-1, 1, (b, m, a)).astype(np.float32),
                                      rewards=rng.normal(size=(b, m)).astype(np.float32),
                                      next_obs=rng.normal(size=(b, m, o)).astype(np.float32)), torch.device("cpu"))
               for _ in range(8)]
    stacked = MADDPG(m, o, a, mc, seed=0)
    loop = LoopMADDPG(stacked)
    (w_stacked, c_stacked), (w_loop, c_loop) = time_updates(stacked.update, batches, reps), \
        time_updates(loop.update, batches, reps)
    print(f"MADDPG update (M={m}, O={o}, A={a}, batch {b}, hidden {list(mc.hidden)}, 1 thread, median of {reps}):")
    print(f"  {'':18s} {'wall':>9s} {'CPU':>9s}")
    print(f"  stacked (baddbmm)  {w_stacked * 1e3:6.2f} ms {c_stacked * 1e3:6.2f} ms")
    print(f"  per-agent loop     {w_loop * 1e3:6.2f} ms {c_loop * 1e3:6.2f} ms")
    print(f"  speed-up           {w_loop / w_stacked:6.2f} x  {c_loop / c_stacked:6.2f} x   (target: stacked <= 8 ms)")

    episodes = 2 if args.quick else 4
    warmup = b  # updates start as soon as a batch is in the buffer, so almost every slot updates
    bench_cfg = dataclasses.replace(cfg, maddpg=dataclasses.replace(
        mc, warmup_steps=warmup, eval_every=10_000, checkpoint_every=10_000, eval_episodes=1))
    t0, c0 = time.perf_counter(), time.process_time()
    result = train(bench_cfg, "lere_opt", motion="fm", episodes=episodes, seed=0, progress=False,
                   eval_seeds=(10_000,))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    steps = result.env_steps
    sps_updates = float(np.mean([h["steps_per_s"] for h in result.history[1:]]))
    print(f"End-to-end FM training ({episodes} episodes x {sc.episode_length} slots, lere_opt, updates every slot "
          f"after {warmup} warm-up steps, 1 thread):")
    print(f"  {steps} env steps in {wall:.1f} s wall, {cpu:.1f} s CPU (incl. set-up and the final evaluation)")
    print(f"  {sps_updates:.1f} env steps/s wall with updates (episodes after the first)")
    # The cost of one training step on one core: an FM env step plus one update (CPU time, so the
    # estimate does not depend on how busy a shared machine is).
    env = UavCellFreeEnv(sc, motion="fm", reward=get_reward("lere_opt"))
    env.reset_arrays(seed=0)
    act_rng = np.random.default_rng(1)
    n_env = 20 if args.quick else 60
    c0 = time.process_time()
    for _ in range(n_env):
        if env.step_arrays(act_rng.uniform(-1, 1, (m, a)))[2]:
            env.reset_arrays()
    env_cpu = (time.process_time() - c0) / n_env
    paper_episodes = 2_000
    paper_steps = paper_episodes * sc.episode_length
    per_step = env_cpu + c_stacked
    print(f"  FM env step {env_cpu * 1e3:.1f} ms CPU + update {c_stacked * 1e3:.1f} ms CPU = {per_step * 1e3:.1f} ms "
          f"per training step on one core")
    print(f"  paper-scale run ({paper_episodes} episodes = {paper_steps} steps, preset 'paper'): about "
          f"{paper_steps * per_step / 3600.0:.1f} h of one core ({paper_steps / sps_updates / 3600.0:.1f} h at this "
          "run's wall rate; periodic evaluations add to it)")


if __name__ == "__main__":
    main()
