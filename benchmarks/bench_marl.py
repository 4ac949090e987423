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


def time_updates(fn, batches, reps: int) -> float:
    """Median seconds of ``fn(batch)`` over ``reps`` calls (after two warm-up calls)."""
    fn(batches[0])
    fn(batches[1])
    times = []
    for i in range(reps):
        t0 = time.perf_counter()
        fn(batches[i % len(batches)])
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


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
    t_stacked = time_updates(stacked.update, batches, reps)
    t_loop = time_updates(loop.update, batches, reps)
    print(f"MADDPG update (M={m}, O={o}, A={a}, batch {b}, hidden {list(mc.hidden)}, 1 thread, median of {reps}):")
    print(f"  stacked (baddbmm)  {t_stacked * 1e3:8.2f} ms")
    print(f"  per-agent loop     {t_loop * 1e3:8.2f} ms")
    print(f"  speed-up           {t_loop / t_stacked:8.2f} x   (target: stacked <= 8 ms)")

    episodes = 2 if args.quick else 4
    warmup = b  # updates start as soon as a batch is in the buffer, so almost every slot updates
    bench_cfg = dataclasses.replace(cfg, maddpg=dataclasses.replace(
        mc, warmup_steps=warmup, eval_every=10_000, checkpoint_every=10_000, eval_episodes=1))
    t0 = time.perf_counter()
    result = train(bench_cfg, "lere_opt", motion="fm", episodes=episodes, seed=0, progress=False,
                   eval_seeds=(10_000,))
    wall = time.perf_counter() - t0
    steps = result.env_steps
    sps_updates = float(np.mean([h["steps_per_s"] for h in result.history[1:]]))
    print(f"End-to-end FM training ({episodes} episodes x {sc.episode_length} slots, lere_opt, updates every slot "
          f"after {warmup} warm-up steps, 1 thread):")
    print(f"  {steps} env steps in {wall:.1f} s (incl. set-up and the final evaluation)")
    print(f"  {sps_updates:.1f} env steps/s with updates (episodes after the first)")
    paper_episodes = 2_000
    paper_steps = paper_episodes * sc.episode_length
    hours = paper_steps / sps_updates / 3600.0
    print(f"  paper-scale run ({paper_episodes} episodes = {paper_steps} steps, preset 'paper'): "
          f"about {hours:.1f} h on one core (training only; periodic evaluations add to it)")


if __name__ == "__main__":
    main()
