"""Beyond the paper: an FM-scored black-box search as a reference for what is achievable.

For each test layout (UEs and initial UAV states of a fixed test seed), scipy's differential
evolution searches the M target positions in Q. A candidate is scored by running the real FM
episode: every slot each UAV commands the (per-slot capped) move toward its target, the quadrotors
fly it under the flight controller, and the downlink uses channel-quality-proportional power at the
realized positions; the score is the episode's S_ep. The K-means-PPA targets seed the population, so
the search never reports less than that baseline's deployment. The learned policies and baselines
are then tested on the same layouts, and the table shows how far each is from the search.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution

from lere.experiments.core import METHOD_REWARDS, ExperimentOutput, ReproContext, Table
from lere.experiments.convergence import main_jobs

__all__ = ["TargetPolicy", "fm_score", "search_layout", "run"]


class TargetPolicy:
    """Fly toward fixed targets (capped per slot) with PPA power; a :class:`lere.env.Policy`."""

    name = "targets"

    def __init__(self, targets: np.ndarray) -> None:
        self.targets = np.asarray(targets, dtype=np.float64)

    def reset(self, env) -> None:
        if self.targets.shape != (env.n_agents, 3):
            raise ValueError(f"targets must have shape ({env.n_agents}, 3), got {self.targets.shape}")

    def act(self, obs: np.ndarray, env) -> np.ndarray:
        from lere.baselines.kmeans_ppa import ppa_power
        from lere.env.actions import position_to_action, power_to_action

        a_q = position_to_action(self.targets, env.uav_positions, env.config)
        return np.concatenate([a_q, power_to_action(ppa_power(env.beta), env.config, env.ue_order)], axis=1)


def fm_score(env, targets: np.ndarray, seed: int) -> float:
    """S_ep of one FM episode flying toward ``targets`` from the layout of test seed ``seed``."""
    from lere.marl.rollout import run_policy_episode

    return float(run_policy_episode(env, TargetPolicy(targets), seed).metrics["S_ep"])


def search_layout(ctx: ReproContext, seed: int) -> tuple[np.ndarray, float, float, int]:
    """(best targets, their S_ep, the K-means-PPA targets' S_ep, evaluations) for one test layout."""
    from lere.baselines import KMeansPPA
    from lere.env import UavCellFreeEnv
    from lere.rewards import get_reward

    scenario = ctx.config().scenario
    env = UavCellFreeEnv(scenario, motion="fm", reward=get_reward("lere_opt"), realizations=ctx.preset.realizations)
    env.reset_arrays(seed=seed)
    kmeans = KMeansPPA(seed=ctx.seed)
    kmeans.reset(env)
    x0 = kmeans.targets.reshape(-1)
    lo, hi = np.array(scenario.region_low), np.array(scenario.region_high)
    bounds = list(zip(np.tile(lo, scenario.n_uavs), np.tile(hi, scenario.n_uavs)))
    evaluations = 0

    def objective(x: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        return -fm_score(env, x.reshape(scenario.n_uavs, 3), seed)

    baseline = -objective(x0)
    res = differential_evolution(objective, bounds, x0=x0, maxiter=ctx.preset.oracle_generations, popsize=2,
                                 seed=ctx.seed + seed, polish=False, init="latinhypercube", tol=0.0)
    best = res.x.reshape(scenario.n_uavs, 3)
    best_score = -float(res.fun)
    if baseline > best_score:
        best, best_score = kmeans.targets, baseline
    return best, best_score, baseline, evaluations


def _policy_scores(ctx: ReproContext, seeds: list[int]) -> dict[str, list[float]]:
    """FM-test S_ep of the FM-trained policies and the baselines on the oracle's layouts."""
    from lere.baselines import POLICIES
    from lere.marl import evaluate, load_run

    scenario = ctx.config().scenario
    scores: dict[str, list[float]] = {}
    jobs = main_jobs(ctx)
    ctx.run_jobs([jobs[(m, "fm", ctx.preset.seeds[0])] for m in METHOD_REWARDS])
    for method in METHOD_REWARDS:
        job = jobs[(method, "fm", ctx.preset.seeds[0])]
        _, agent, _ = load_run(Path(job.out) / "train")
        scores[f"{method}-FM"] = [float(evaluate(agent.policy(), scenario, motion="fm", episodes=1, seed=s).S_ep[0])
                                  for s in seeds]
    baselines = (("kmeans-ppa", "K-means-PPA"), ("lloyd-ppa", "Lloyd-PPA"), ("random", "Random"), ("hover", "Hover"))
    for name, label in baselines:
        scores[label] = [float(evaluate(POLICIES[name](), scenario, motion="fm", episodes=1, seed=s).S_ep[0])
                         for s in seeds]
    return scores


def run(ctx: ReproContext) -> ExperimentOutput:
    from tqdm import tqdm

    seeds = [10_000 + ctx.seed + i for i in range(ctx.preset.oracle_layouts)]
    oracle, evals, seconds = [], [], []
    from lere.marl import evaluate

    scenario = ctx.config().scenario
    for seed in tqdm(seeds, desc="oracle layouts", disable=not ctx.progress):
        start = time.perf_counter()
        targets, _, _, n = search_layout(ctx, seed)
        # Re-score the winner through the same evaluation path (and realizations) as every policy.
        oracle.append(float(evaluate(TargetPolicy(targets), scenario, motion="fm", episodes=1, seed=seed).S_ep[0]))
        evals.append(n)
        seconds.append(time.perf_counter() - start)
    scores = _policy_scores(ctx, seeds)
    rows = [["FM-scored search (oracle)", float(np.mean(oracle)), 100.0, int(np.sum(evals))]]
    for name, values in scores.items():
        rows.append([name, float(np.mean(values)), 100.0 * float(np.mean(values)) / float(np.mean(oracle)), "--"])
    out = ExperimentOutput(key="oracle", title="Distance to an FM-scored black-box search (beyond the paper)")
    out.tables.append(Table(
        name="oracle", caption=f"FM-test S_ep [bit/s/Hz] on {len(seeds)} test layouts (test seeds {seeds[0]}..): "
                               "the differential-evolution search over targets, scored by FM execution, versus the "
                               "policies",
        columns=["policy", "S_ep", "% of search", "search evaluations"], rows=rows))
    out.notes.append(f"Search: scipy differential evolution, {ctx.preset.oracle_generations} generations, popsize 2 "
                     f"per dimension, K-means-PPA targets in the initial population; {np.mean(seconds):.1f} s per "
                     f"layout. The search scores candidates with {ctx.preset.realizations} Monte Carlo realizations "
                     "per slot and the same disturbance stream for every candidate of a layout; its winner and "
                     "every policy are then tested the same way (evaluation realizations).")
    return out
