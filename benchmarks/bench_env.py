"""Benchmark of one FM environment slot (M=4, K=10, N=6, R=200) with its breakdown, same run.

Times ``UavCellFreeEnv.step_arrays`` end to end (reward ``lere_opt``, random actions, episodes reset
as they end) and, on the same inputs, its parts: flight (``execute_fm``, Algorithm 1 for 4 UAVs),
radio (``channel_statistics`` + ``downlink_terms``), observation (``build_observations``) and reward
(``evaluate`` of the step record); "env overhead" is the rest (action checks and mapping, the step
record, bookkeeping). The reference step replaces the compiled flight kernel by the plain numpy
loop (``execute_fm_reference``); the radio engine has no plain per-realization reference, so its
share is the same in both. Then the batched environment (``UavCellFreeVecEnv``, docs/design.md
"Batched environment"): steps/s for E = 1, 4, 16 episodes per step against E sequential envs, and
``evaluate`` of 20 FM test episodes (R = eval_realizations) one by one against all at once, and one generation of
the oracle's FM-scored search (24 candidates of one layout: ``fm_score`` one by one against ``fm_scores``), each pair
timed in the same run. Then the reward's share of an FM step with the reward evaluated in-process (the named
reward, trusted) and in its worker process (the same code loaded with ``load_reward``, as generated code is;
docs/design.md "Reward sandbox"), the two envs stepped alternately on the same seeds and actions. One process,
one thread (and the reward worker). Example::

    python benchmarks/bench_env.py            # or: lere bench env
    python benchmarks/bench_env.py --quick
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

TARGET_MS = 1.5  # issue 16: one FM slot on one core
REWARD_SHARE_TARGET = 0.10  # issue 28: the sandboxed reward's share of an FM step at R = 200
EVAL_TARGET_RATIO = 3.0


def _median_time(fn, reps: int) -> float:
    """Median seconds per call after one warm-up call."""
    fn()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (smoke check)")
    args = parser.parse_args(argv)

    from lere.config import RadioParams, ScenarioConfig
    from lere.env import UavCellFreeEnv
    from lere.env.actions import map_position, map_power
    from lere.env.observation import build_observations
    from lere.flight import execute_fm, execute_fm_reference
    from lere.radio import channel_statistics, downlink_terms
    from lere.rewards import get_reward

    cfg = ScenarioConfig(n_uavs=4, n_ues=10, radio=RadioParams(n_antennas=6, realizations=200))
    reward = get_reward("lere_opt")
    env = UavCellFreeEnv(cfg, motion="fm", reward=reward)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    env.reset_arrays(seed=0)
    env.step_arrays(rng.uniform(-1, 1, (env.n_agents, env.action_dim)))
    print(f"first slot (JIT compile or numba cache load included): {time.perf_counter() - t0:.2f} s")

    # Each iteration times one env step, then its parts on the same inputs, so that load changes on a
    # shared machine hit the total and the parts alike; medians over the iterations.
    n_steps = 60 if args.quick else 400
    env.reset_arrays(seed=1)
    low, high = np.array(cfg.region_low), np.array(cfg.region_high)
    part_rng = np.random.default_rng(2)
    rows = []
    for _ in range(n_steps):
        if env.t >= cfg.episode_length:
            env.reset_arrays()
        a = rng.uniform(-1, 1, (env.n_agents, env.action_dim))
        state = env.flight_state
        t0 = time.perf_counter()
        _, _, _, info = env.step_arrays(a)
        t1 = time.perf_counter()
        q_tgt = map_position(a[:, :3], state.position, cfg)
        rho = map_power(a[:, 3:], cfg)
        t2 = time.perf_counter()
        after, _ = execute_fm(state, q_tgt, cfg.flight, rng=part_rng, bounds=(low, high))
        t3 = time.perf_counter()
        stats = channel_statistics(after.position, env.ue_positions, cfg.radio, env.realizations, part_rng,
                                   area=tuple(cfg.area_size))
        terms = downlink_terms(stats, rho)
        t4 = time.perf_counter()
        build_observations(cfg, after.x, rho, env.ue_positions, stats.beta, terms.total_interference, terms.se,
                           cfg.radio.noise_power)
        t5 = time.perf_counter()
        reward.evaluate(info["record"])
        t6 = time.perf_counter()
        rows.append((t1 - t0, t3 - t2, t4 - t3, t5 - t4, t6 - t5))
    rows = np.array(rows)
    total, t_flight, t_radio, t_obs, t_reward = np.median(rows, axis=0)
    overhead = float(np.median(rows[:, 0] - rows[:, 1:].sum(axis=1)))
    t_flight_ref = _median_time(
        lambda: execute_fm_reference(state, q_tgt, cfg.flight, rng=part_rng, bounds=(low, high)),
        3 if args.quick else 10)
    reference = total - t_flight + t_flight_ref

    print(f"\none FM slot, M={cfg.n_uavs}, K={cfg.n_ues}, N={cfg.radio.n_antennas}, R={env.realizations}, "
          f"N_f={cfg.flight.n_steps} (medians of {n_steps} steps)")
    print(f"  {'part':<34}{'ms':>9}{'share':>8}")
    for name, t in (("flight (execute_fm, compiled)", t_flight), ("radio (statistics + DL terms)", t_radio),
                    ("observation", t_obs), (f"reward ({getattr(reward, 'name', '?')})", t_reward),
                    ("env overhead (mapping, record)", overhead)):
        print(f"  {name:<34}{t * 1e3:>9.3f}{t / total:>8.1%}")
    print(f"  {'total step_arrays':<34}{total * 1e3:>9.3f}")
    print(f"\nreference step (numpy flight loop {t_flight_ref * 1e3:.1f} ms in place of the kernel): "
          f"{reference * 1e3:.1f} ms; ratio {reference / total:.1f}x")
    status = "met" if total * 1e3 <= TARGET_MS else "MISSED"
    print(f"target: <= {TARGET_MS:.1f} ms per step ({status})")
    _reward_share(cfg, args.quick)
    _batched_steps(cfg, reward, args.quick)
    _batched_evaluation(cfg, args.quick)
    _oracle_generation(cfg, args.quick)
    return 0


def _batched_steps(cfg, reward, quick: bool) -> None:
    """Steps/s of UavCellFreeVecEnv against E sequential envs; the two alternate slot by slot so that load
    changes hit both alike."""
    from lere.env import UavCellFreeEnv, UavCellFreeVecEnv

    print(f"\nbatched env, FM, R={cfg.radio.realizations} (medians of per-slot times; steps = env steps, E per slot)")
    print(f"  {'E':>3}{'batched steps/s':>17}{'sequential steps/s':>20}{'ratio':>8}")
    rng = np.random.default_rng(3)
    for n_envs in (1, 4, 16):
        vec = UavCellFreeVecEnv(cfg, motion="fm", num_envs=n_envs, reward=reward)
        envs = [UavCellFreeEnv(cfg, motion="fm", reward=reward) for _ in range(n_envs)]
        seeds = list(range(100, 100 + n_envs))
        vec.reset_arrays(seeds)
        for env, s in zip(envs, seeds):
            env.reset_arrays(seed=s)
        rows = []
        for _ in range(max(3, (20 if quick else 240) // n_envs)):
            if vec.t >= cfg.episode_length:
                vec.reset_arrays()
                for env in envs:
                    env.reset_arrays()
            a = rng.uniform(-1, 1, (n_envs, vec.n_agents, vec.action_dim))
            t0 = time.perf_counter()
            vec.step_arrays(a)
            t1 = time.perf_counter()
            for env, a_e in zip(envs, a):
                env.step_arrays(a_e)
            rows.append((t1 - t0, time.perf_counter() - t1))
        batched, sequential = np.median(np.array(rows), axis=0)
        print(f"  {n_envs:>3}{n_envs / batched:>17.0f}{n_envs / sequential:>20.0f}{sequential / batched:>7.2f}x")


def _cpu_seconds(pid: int) -> float:
    """CPU time a process has used [s], user + system, from /proc (Linux, in clock ticks; NaN elsewhere)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()  # after the command name, which may hold spaces
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _reward_share(cfg, quick: bool) -> None:
    """The reward's share of an FM step, in-process against sandboxed: two envs on the same seeds and actions,
    stepped alternately (so load changes hit both alike); each step's reward time is timed inside it by wrapping
    ``evaluate``. Wall time waits for the scheduler whenever the worker must be woken on a busy machine, so the CPU
    time (this process's, plus the worker's from /proc) is reported too. Also checks that the two give the same
    rewards, bit for bit."""
    from lere.env import UavCellFreeEnv
    from lere.rewards import NAMED_REWARDS, get_reward, load_reward

    class Timed:
        """``evaluate`` of ``reward`` with its wall and CPU time kept."""

        def __init__(self, reward) -> None:
            self.reward, self.name, self.wall, self.cpu = reward, reward.name, 0.0, 0.0

        def evaluate(self, record):
            t0, c0 = time.perf_counter(), time.process_time()
            out = self.reward.evaluate(record)
            self.wall, self.cpu = time.perf_counter() - t0, time.process_time() - c0
            return out

    sandboxed = load_reward(NAMED_REWARDS["lere_opt"], name="lere_opt")
    rewards = {"in-process": Timed(get_reward("lere_opt")), "sandboxed (worker)": Timed(sandboxed)}
    envs = {k: UavCellFreeEnv(cfg, motion="fm", reward=r) for k, r in rewards.items()}
    for env in envs.values():
        env.reset_arrays(seed=7)
    rng = np.random.default_rng(8)
    rows, same = [], True
    n_steps = 60 if quick else 400
    worker_cpu = -_cpu_seconds(sandboxed.worker_pid)
    for _ in range(n_steps):
        if envs["in-process"].t >= cfg.episode_length:
            for env in envs.values():
                env.reset_arrays()
        a = rng.uniform(-1, 1, (cfg.n_uavs, envs["in-process"].action_dim))
        row, out = [], []
        for key, env in envs.items():
            t0, c0 = time.perf_counter(), time.process_time()
            out.append(env.step_arrays(a)[1])
            row += [time.perf_counter() - t0, rewards[key].wall, time.process_time() - c0, rewards[key].cpu]
        same &= np.array_equal(out[0], out[1])
        rows.append(row)
    worker_cpu = (worker_cpu + _cpu_seconds(sandboxed.worker_pid)) / n_steps  # mean: /proc counts in whole runs
    med = np.median(np.array(rows), axis=0)
    mean = np.mean(np.array(rows), axis=0)
    print(f"\nreward share of an FM step (lere_opt, R={cfg.radio.realizations}; {n_steps} steps each, stepped "
          "alternately; wall: medians, CPU: means, the worker's included)")
    print(f"  {'reward evaluated':<22}{'step ms':>9}{'reward ms':>11}{'share':>8}{'CPU step':>10}{'CPU reward':>12}"
          f"{'share':>8}")
    shares = {}
    for i, key in enumerate(envs):
        step, rew = med[4 * i], med[4 * i + 1]
        extra = worker_cpu if i == 1 else 0.0
        cpu_step, cpu_rew = mean[4 * i + 2] + extra, mean[4 * i + 3] + extra
        shares[key] = (rew / step, cpu_rew / cpu_step)
        print(f"  {key:<22}{step * 1e3:>9.3f}{rew * 1e3:>11.3f}{rew / step:>8.1%}{cpu_step * 1e3:>10.3f}"
              f"{cpu_rew * 1e3:>12.3f}{cpu_rew / cpu_step:>8.1%}")
    wall_share, cpu_share = shares["sandboxed (worker)"]
    print(f"rewards bit-identical: {same}; target: sandboxed reward <= {REWARD_SHARE_TARGET:.0%} of the step: "
          f"wall {'met' if wall_share <= REWARD_SHARE_TARGET else 'MISSED'}, CPU "
          f"{'met' if cpu_share <= REWARD_SHARE_TARGET else 'MISSED'}; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print(f"worker: {sandboxed.protections}")
    sandboxed.close()


def _batched_evaluation(cfg, quick: bool) -> None:
    """``evaluate`` of a (freshly initialised) MADDPG policy on 20 FM test episodes, one by one then batched."""
    from dataclasses import replace

    import torch

    from lere.config import MaddpgConfig
    from lere.env import UavCellFreeEnv
    from lere.marl.evaluation import evaluate
    from lere.marl.maddpg import MADDPG

    torch.set_num_threads(1)  # as training does (seed_everything); more threads only contend on a loaded machine
    episodes = 20
    if quick:
        cfg = replace(cfg, episode_length=10)
    env = UavCellFreeEnv(cfg)
    policy = MADDPG(env.n_agents, env.obs_dim, env.action_dim, MaddpgConfig(), seed=0).policy()
    times, results = [], []
    for num_envs in (1, None):
        t0 = time.perf_counter()
        results.append(evaluate(policy, cfg, motion="fm", episodes=episodes, num_envs=num_envs))
        times.append(time.perf_counter() - t0)
    same = np.array_equal(results[0].S_ep, results[1].S_ep) and np.array_equal(results[0].PER_ep, results[1].PER_ep)
    ratio = times[0] / times[1]
    print(f"\nevaluate, {episodes} FM test episodes of T={cfg.episode_length} slots, R={cfg.radio.eval_realizations}, "
          f"MADDPG policy: sequential {times[0]:.1f} s, batched (E={episodes}) {times[1]:.1f} s, ratio {ratio:.2f}x "
          f"(S_ep, PER_ep identical: {same})")
    status = "met" if ratio >= EVAL_TARGET_RATIO else "MISSED"
    print(f"target: batched evaluation >= {EVAL_TARGET_RATIO:.0f}x faster ({status})")


def _oracle_generation(cfg, quick: bool) -> None:
    """One FM-scored generation of the oracle (popsize 2 x 3M = 24 target sets, one layout): lone episodes against
    the batched env."""
    from dataclasses import replace

    from lere.env import UavCellFreeEnv, UavCellFreeVecEnv
    from lere.experiments.oracle import fm_score, fm_scores

    if quick:
        cfg = replace(cfg, episode_length=10)
    rng = np.random.default_rng(5)
    candidates = rng.uniform(cfg.region_low, cfg.region_high, (2 * 3 * cfg.n_uavs, cfg.n_uavs, 3))
    env = UavCellFreeEnv(cfg, motion="fm")
    vec = UavCellFreeVecEnv(cfg, motion="fm", num_envs=len(candidates))
    t0 = time.perf_counter()
    alone = [fm_score(env, targets, seed=10_000) for targets in candidates]
    t1 = time.perf_counter()
    batched = fm_scores(vec, candidates, seed=10_000)
    t2 = time.perf_counter()
    print(f"\noracle, one FM-scored generation ({len(candidates)} candidates, T={cfg.episode_length}, "
          f"R={cfg.radio.realizations}): one by one {t1 - t0:.1f} s, batched {t2 - t1:.1f} s, ratio "
          f"{(t1 - t0) / (t2 - t1):.2f}x (scores identical: {np.array_equal(alone, batched)})")


if __name__ == "__main__":
    raise SystemExit(main())
