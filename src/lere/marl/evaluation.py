"""Evaluate any policy (a trained MADDPG actor or a baseline) on fixed test seeds.

Test episode i uses env seed ``seed + i``; the env rebuilds its randomness from the seed, so every
policy, and IM as well as FM execution, sees the same UE layouts, initial UAV states and radio random
numbers (Section VIII-C: matched and mismatched tests on one test set). Reported per episode:
``S_ep`` (mean SE over the last slots), ``PER_ep`` (mean PER), the cooperative return
G = 1/M sum_m sum_t r_m under the env's reward (Eq. (RLAC)) and every reward component's mean and
variance across agents; over episodes, the mean and a 95 % Student-t interval.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats as sps

from lere.config import ScenarioConfig, is_integer
from lere.env import EpisodeRecord, Policy, UavCellFreeEnv, UavCellFreeVecEnv
from lere.env.uav_env import MOTIONS
from lere.marl.rollout import Transition, run_episodes_batched, run_policy_episode
from lere.rewards.terms import EpisodeTermStats, TermStatistics

__all__ = ["EvalResult", "evaluate", "eval_row", "t_interval", "STACKED_DISTANCE", "MAX_BATCH"]

STACKED_DISTANCE = 50.0
"""[m] two UAVs closer than this at the end of an episode count as stacked (``stacked_fraction``)"""
MAX_BATCH = 32
"""most test episodes stepped together: bounds the stacked radio draws (~0.8 MB per episode at R = 1000)"""


def t_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """Two-sided Student-t confidence interval of the mean; (nan, nan) for fewer than two values."""
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"values must be one-dimensional, got shape {x.shape}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")
    if x.size < 2:
        return (math.nan, math.nan)
    half = sps.t.ppf(0.5 + level / 2.0, df=x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
    return (float(x.mean() - half), float(x.mean() + half))


@dataclass(frozen=True)
class EvalResult:
    """Per-episode metrics on the test seeds and their summaries."""

    policy: str
    motion: str
    seeds: tuple[int, ...]
    S_ep: np.ndarray
    """(E,) mean SE over the last ``se_window`` slots per episode [bit/s/Hz]"""
    PER_ep: np.ndarray
    """(E,) mean PER over all UAVs and slots per episode"""
    returns: np.ndarray
    """(E,) cooperative return under the env's reward"""
    terms: tuple[TermStatistics, ...]
    """per episode: the return and every reward component's and state metric's mean / var across agents"""
    closest_pair: np.ndarray | None = None
    """(E,) the smallest distance between two UAVs at the end of each episode [m] (stacked UAVs serve
    the same users: a deployment failure the S_ep average can hide)"""
    records: tuple[EpisodeRecord, ...] | None = None
    """the logged episodes (``keep_records=True``), with reward terms in their meta"""
    n_antennas: int = 0
    realizations: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def S_ep_mean(self) -> float:
        return float(np.mean(self.S_ep))

    @property
    def PER_ep_mean(self) -> float:
        return float(np.mean(self.PER_ep))

    @property
    def S_ep_ci(self) -> tuple[float, float]:
        return t_interval(self.S_ep)

    @property
    def PER_ep_ci(self) -> tuple[float, float]:
        return t_interval(self.PER_ep)

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (an undefined interval, from one episode, is null; a lower bound below 0 is
        clipped to 0, since S_ep and PER_ep are non-negative: a t-interval from few episodes can reach below)."""
        def ci(pair: tuple[float, float]) -> list[float] | None:
            return None if math.isnan(pair[0]) else [max(0.0, pair[0]), pair[1]]

        return {"policy": self.policy, "motion": self.motion, "episodes": len(self.seeds),
                "seeds": list(self.seeds), "n_antennas": self.n_antennas, "realizations": self.realizations,
                "S_ep_mean": self.S_ep_mean, "S_ep_ci95": ci(self.S_ep_ci),
                "PER_ep_mean": self.PER_ep_mean, "PER_ep_ci95": ci(self.PER_ep_ci),
                "return_mean": float(np.mean(self.returns)),
                "S_ep": self.S_ep.tolist(), "PER_ep": self.PER_ep.tolist(), "returns": self.returns.tolist(),
                **({} if self.closest_pair is None else {
                    "closest_pair": self.closest_pair.tolist(),
                    "closest_pair_median": float(np.median(self.closest_pair)),
                    "stacked_fraction": float(np.mean(self.closest_pair < STACKED_DISTANCE))}),
                **self.extra}


def evaluate(policy: Policy, config: ScenarioConfig | None = None, motion: str = "fm", episodes: int = 10,
             seed: int = 10_000, realizations: int | None = None, keep_records: bool = False,
             reward: Any = None, progress: bool = False, seeds: Sequence[int] | None = None,
             num_envs: int | None = None) -> EvalResult:
    """Run ``policy`` for ``episodes`` test episodes with seeds ``seed, seed+1, ...`` (or the explicit
    ``seeds``, which then replace ``seed`` and ``episodes``).

    ``realizations`` defaults to ``config.radio.eval_realizations``; ``reward`` (an object with
    ``evaluate(record)``; None: the env's default ``lere_opt``) only sets the logged return and terms,
    never the policy's actions. A policy with ``act_batch`` (no per-episode state, ``lere.env.policy``)
    runs ``num_envs`` episodes at a time on a ``UavCellFreeVecEnv`` (None: all, at most
    ``MAX_BATCH``; 1: one by one), with the results of the one-by-one run; other policies run one by one.
    """
    config = ScenarioConfig() if config is None else config
    if not isinstance(config, ScenarioConfig):
        raise ValueError(f"config must be a ScenarioConfig, got {type(config).__name__}")
    if motion not in MOTIONS:
        raise ValueError(f"motion must be one of {list(MOTIONS)}, got {motion!r}")
    if not is_integer(episodes, 1):
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if not is_integer(seed, 0):
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if num_envs is not None and not is_integer(num_envs, 1):
        raise ValueError(f"num_envs must be None or an integer >= 1, got {num_envs!r}")
    if not (callable(getattr(policy, "act", None)) and callable(getattr(policy, "reset", None))):
        raise ValueError(f"policy must implement reset(env) and act(obs, env), got {type(policy).__name__}")
    realizations = config.radio.eval_realizations if realizations is None else realizations
    if seeds is None:
        seeds = tuple(int(seed) + i for i in range(int(episodes)))
    else:
        seeds = tuple(int(s) for s in seeds)
        if not seeds or any(s < 0 for s in seeds):
            raise ValueError(f"seeds must be a non-empty sequence of non-negative integers, got {seeds!r}")
    name = getattr(policy, "name", type(policy).__name__)
    batch = 1 if not callable(getattr(policy, "act_batch", None)) else \
        min(len(seeds), MAX_BATCH if num_envs is None else int(num_envs))
    bar: Any = None
    if progress:
        from lere.progress import progress_bar

        bar = progress_bar(total=len(seeds), desc=f"evaluate {name} ({motion})", unit="ep")
    env_args = dict(config=config, motion=motion, reward=reward, realizations=realizations, keep_records=keep_records)
    env = UavCellFreeEnv(**env_args) if batch == 1 else None
    vecs: dict[int, UavCellFreeVecEnv] = {}
    episodes_out = []
    for start in range(0, len(seeds), batch):
        chunk = seeds[start:start + batch]
        accs = [EpisodeTermStats(config.n_uavs) for _ in chunk]

        def add(e: int, tr: Transition) -> None:
            accs[e].add(tr.rewards, tr.info["reward_terms"], tr.info["record"])

        if env is not None:
            metrics = [run_policy_episode(env, policy, chunk[0], on_step=lambda tr: add(0, tr)).metrics]
            envs: Sequence[UavCellFreeEnv] = (env,)
        else:
            if len(chunk) not in vecs:  # the full chunks and the last, shorter one
                vecs[len(chunk)] = UavCellFreeVecEnv(num_envs=len(chunk), **env_args)
            vec = vecs[len(chunk)]
            metrics = [r.metrics for r in run_episodes_batched(
                vec, lambda obs, vec=vec: policy.act_batch(obs, vec.envs), chunk,
                on_step=add,
                on_reset=lambda v: [policy.reset(sub) for sub in v.envs])]
            envs = vec.envs
        episodes_out += [_episode_result(sub, s, m, acc, name, keep_records)
                         for sub, s, m, acc in zip(envs, chunk, metrics, accs)]
        if bar is not None:
            bar.update(len(chunk))
    if bar is not None:
        bar.close()
    s_ep, per_ep, terms, closest, records = zip(*episodes_out)
    return EvalResult(policy=name, motion=motion, seeds=seeds, S_ep=np.asarray(s_ep), PER_ep=np.asarray(per_ep),
                      returns=np.asarray([t.cooperative_return for t in terms]), terms=tuple(terms),
                      closest_pair=np.asarray(closest), records=tuple(records) if keep_records else None,
                      n_antennas=config.radio.n_antennas, realizations=int(realizations))


def _episode_result(env: UavCellFreeEnv, seed: int, metrics: dict[str, float], acc: EpisodeTermStats,
                    name: str, keep_records: bool) -> tuple[float, float, TermStatistics, float, Any]:
    """One finished test episode: S_ep, PER_ep, the reward summary, the closest UAV pair and its record."""
    summary = acc.summary()
    q = env.uav_positions
    pair = np.linalg.norm(q[:, None, :] - q[None, :, :], axis=2) + np.diag(np.full(len(q), np.inf))
    record = env.episode_record(meta={"policy": name, "seed": seed, "reward_summary": summary.to_row()}) \
        if keep_records else None
    return metrics["S_ep"], metrics["PER_ep"], summary, float(pair.min()) if len(q) > 1 else math.inf, record


def eval_row(result: EvalResult) -> dict[str, Any]:
    """A periodic evaluation: the metric summaries plus the reward terms averaged over the test episodes."""
    summary = result.summary()
    row = {k: summary[k] for k in ("S_ep_mean", "S_ep_ci95", "PER_ep_mean", "PER_ep_ci95", "return_mean")}
    row.update({k: v for k, v in TermStatistics.average(result.terms).to_row().items() if k != "return"})
    return row
