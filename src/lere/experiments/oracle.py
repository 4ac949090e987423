"""Beyond the paper: an FM-scored black-box search as a reference for what is achievable.

For each test layout (UEs and initial UAV states of a fixed test seed), scipy's differential
evolution searches the M target positions in Q, in two stages:

1. **static**: a candidate is scored by the average downlink SE with the UAVs at the targets and PPA
   power (:func:`lere.baselines.kmeans_ppa.ppa_mean_se`, common random numbers), all of a generation's
   candidates in one batched radio call: cheap enough for thousands of evaluations, starting from the
   K-means-PPA targets;
2. **FM-scored**: a candidate is scored by running the real FM episode (every slot each UAV commands
   the per-slot capped move toward its target, the quadrotors fly it under the flight controller, the
   downlink uses PPA power at the realized positions; the score is the episode's S_ep), starting from
   the static winner. A generation's candidates fly together in one ``UavCellFreeVecEnv`` (one flight
   kernel call and one radio call per slot for all of them), every sub-environment reset with the
   layout's seed: each candidate's score is exactly the one a lone episode gives (:func:`fm_scores`).

The K-means-PPA targets and the static winner are FM-scored too, so the search never reports less
than either. The learned policies and baselines are then tested on the same layouts, and the table
shows how far each is from the search.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution

from lere.baselines.kmeans_ppa import ppa_mean_se
from lere.config import ScenarioConfig
from lere.experiments.core import METHOD_REWARDS, ExperimentOutput, ReproContext, Table
from lere.experiments.convergence import main_jobs

__all__ = ["TargetPolicy", "fm_score", "fm_scores", "static_search", "search_layout", "run"]

STATIC_REALIZATIONS = 32
"""channel draws per static candidate (common random numbers: the ranking, not the level, matters; 8
already rank the K-means prior's altitudes as 200 do, docs/design.md "Learner")"""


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


def _target_sets(x: np.ndarray, n_uavs: int) -> np.ndarray:
    """scipy's vectorized candidates x (3M, S) as S target sets (S, M, 3)."""
    return np.ascontiguousarray(x.T).reshape(-1, n_uavs, 3)


def fm_scores(vec, target_sets: np.ndarray, seed: int) -> np.ndarray:
    """:func:`fm_score` of each of the S target sets (S, M, 3), flown together in the ``UavCellFreeVecEnv``
    ``vec`` (S sub-environments, all reset with ``seed``): entry s equals ``fm_score(env, target_sets[s], seed)``
    for a lone env of the same scenario, motion and realizations."""
    from lere.marl.rollout import run_episodes_batched

    target_sets = np.asarray(target_sets, dtype=np.float64)
    if target_sets.shape != (vec.num_envs, vec.n_agents, 3):
        raise ValueError(f"target_sets must have shape (num_envs, M, 3) = ({vec.num_envs}, {vec.n_agents}, 3), "
                         f"got {target_sets.shape}")
    policies = [TargetPolicy(t) for t in target_sets]

    def act(obs: np.ndarray) -> np.ndarray:
        return np.stack([p.act(o, env) for p, o, env in zip(policies, obs, vec.envs)])

    rollouts = run_episodes_batched(vec, act, [seed] * vec.num_envs,
                                    on_reset=lambda v: [p.reset(env) for p, env in zip(policies, v.envs)])
    return np.array([r.metrics["S_ep"] for r in rollouts])


def search_layout(ctx: ReproContext, seed: int) -> tuple[np.ndarray, float, float, int]:
    """(best targets, their S_ep, the K-means-PPA targets' S_ep, evaluations) for one test layout."""
    from lere.baselines import KMeansPPA
    from lere.env import UavCellFreeEnv, UavCellFreeVecEnv

    scenario = ctx.config().scenario
    env = UavCellFreeEnv(scenario, motion="fm", realizations=ctx.preset.realizations)
    env.reset_arrays(seed=seed)
    kmeans = KMeansPPA(seed=ctx.seed)
    kmeans.reset(env)
    lo, hi = np.array(scenario.region_low), np.array(scenario.region_high)
    bounds = list(zip(np.tile(lo, scenario.n_uavs), np.tile(hi, scenario.n_uavs)))
    static, _ = static_search(scenario, env.ue_positions, kmeans.targets, bounds,
                              ctx.preset.oracle_static_generations, seed=ctx.seed + seed)
    evaluations = 0
    vecs: dict[int, UavCellFreeVecEnv] = {}  # by generation size (the first may differ by a few)

    def objective(x: np.ndarray) -> np.ndarray:
        nonlocal evaluations
        sets = _target_sets(x, scenario.n_uavs)
        size = len(sets)
        if size not in vecs:
            vecs[size] = UavCellFreeVecEnv(scenario, motion="fm", num_envs=size,
                                           realizations=ctx.preset.realizations)
        evaluations += size
        return -fm_scores(vecs[size], sets, seed)

    baseline = -float(objective(kmeans.targets.reshape(-1, 1))[0])
    candidates = [(baseline, kmeans.targets), (-float(objective(static.reshape(-1, 1))[0]), static)]
    res = differential_evolution(objective, bounds, x0=static.reshape(-1), maxiter=ctx.preset.oracle_generations,
                                 popsize=2, seed=ctx.seed + seed, polish=False, init="latinhypercube", tol=0.0,
                                 vectorized=True, updating="deferred")
    candidates.append((-float(res.fun), res.x.reshape(scenario.n_uavs, 3)))
    best_score, best = max(candidates, key=lambda c: c[0])
    return best, best_score, baseline, evaluations


def static_search(scenario: ScenarioConfig, ue_positions: np.ndarray, start: np.ndarray,
                  bounds: list[tuple[float, float]], generations: int, seed: int) -> tuple[np.ndarray, float]:
    """(targets (M,3), their static score): differential evolution of the M target positions from
    ``start`` (M,3), each candidate scored by :func:`ppa_mean_se` with the UAVs at the targets
    (:data:`STATIC_REALIZATIONS` draws, one generator seed for every candidate); a generation is one
    batched radio call."""
    m = scenario.n_uavs

    def objective(x: np.ndarray) -> np.ndarray:
        sets = _target_sets(x, m)
        return -ppa_mean_se(sets, ue_positions, scenario, STATIC_REALIZATIONS, seed=seed)

    res = differential_evolution(objective, bounds, x0=np.asarray(start, dtype=np.float64).reshape(-1),
                                 maxiter=generations, popsize=15, seed=seed, polish=False, init="latinhypercube",
                                 vectorized=True, updating="deferred")
    return res.x.reshape(m, 3), -float(res.fun)


def _policy_scores(ctx: ReproContext, seeds: list[int]) -> dict[str, list[float]]:
    """FM-test S_ep of the FM-trained policies and the baselines on the oracle's layouts (one ``evaluate`` per
    policy: batched where the policy allows it, with the one-by-one results)."""
    from lere.baselines import POLICIES
    from lere.marl import evaluate, load_run

    scenario = ctx.config().scenario
    scores: dict[str, list[float]] = {}
    jobs = main_jobs(ctx)
    ctx.run_jobs([jobs[(m, "fm", ctx.preset.seeds[0])] for m in METHOD_REWARDS])
    for method in METHOD_REWARDS:
        job = jobs[(method, "fm", ctx.preset.seeds[0])]
        _, agent, _ = load_run(Path(job.out) / "train")
        scores[f"{method}-FM"] = [float(v) for v in evaluate(agent.policy(), scenario, motion="fm", seeds=seeds).S_ep]
    baselines = (("kmeans-ppa", "K-means-PPA"), ("lloyd-ppa", "Lloyd-PPA"), ("random", "Random"), ("hover", "Hover"))
    for name, label in baselines:
        scores[label] = [float(v) for v in evaluate(POLICIES[name](), scenario, motion="fm", seeds=seeds).S_ep]
    return scores


def _tested_on(scenario, seeds: list[int]) -> str:
    """What the oracle's test seeds vary: whole layouts, or (one layout kept) the initial states and radio draws."""
    if scenario.ue_layout == "fixed":
        return (f"{len(seeds)} test episode(s) of the one user layout (test seeds {seeds[0]}..: initial UAV states "
                "and radio draws)")
    return f"{len(seeds)} test layout(s) (test seeds {seeds[0]}..)"


def run(ctx: ReproContext) -> ExperimentOutput:
    from lere.progress import progress_bar

    seeds = [10_000 + ctx.seed + i for i in range(ctx.preset.oracle_layouts)]
    oracle, evals, seconds = [], [], []
    from lere.marl import evaluate

    scenario = ctx.config().scenario
    for seed in progress_bar(seeds, desc="oracle layouts", disable=not ctx.progress):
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
        name="oracle", caption=f"FM-test S_ep [bit/s/Hz] on {_tested_on(scenario, seeds)}: the "
                               "differential-evolution search over targets, scored by FM execution, versus the "
                               "policies",
        columns=["policy", "S_ep", "% of search", "search evaluations"], rows=rows))
    out.notes.append(f"Search: scipy differential evolution, first {ctx.preset.oracle_static_generations} "
                     f"generations (popsize 15 per dimension) scored by the static SE at the targets from the "
                     f"K-means-PPA targets, then {ctx.preset.oracle_generations} FM-scored generations (popsize 2 "
                     f"per dimension) from the static winner; {np.mean(seconds):.1f} s per layout. "
                     f"The search scores candidates with {ctx.preset.realizations} Monte Carlo realizations "
                     "per slot and the same disturbance stream for every candidate of a layout; its winner and "
                     "every policy are then tested the same way (evaluation realizations).")
    return out
