"""Executability screening and the reward logic alignment check (RLAC, Eq. (RLAC)).

A candidate is executable when the reward loader accepts it (static checks, a timed child-process run
on check records) *and* it scores every episode of the bank in-process. RLAC re-scores the bank of
logged offline episodes under the candidate: the bank is split by task performance (S_ep) into the
top ``well_fraction`` (T_well) and the bottom ``well_fraction`` (T_poor), and the candidate passes only
if ``min_{T_well} G(tau|R) > max_{T_poor} G(tau|R)``. Logic feedback compares the lowest-return well
episode with the highest-return poor episode component by component: each component's share of the
cooperative return is ``w * sum_t G_i[t]`` (global) or ``w * (1/M) sum_m sum_t L_jm[t]`` (local), and
the shares add up to the return exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lere.record import EpisodeRecord, StepRecord

__all__ = ["EpisodeBank", "RlacResult", "ScreenResult", "rlac_check", "component_contributions",
           "screen_candidate"]


@dataclass(frozen=True)
class EpisodeBank:
    """Logged offline episodes with their task metrics (``meta["S_ep"]``, ``meta["PER_ep"]``, ``meta["id"]``)."""

    episodes: tuple[EpisodeRecord, ...]

    def __post_init__(self) -> None:
        if len(self.episodes) < 2:
            raise ValueError(f"episodes: an RLAC bank needs at least 2 episodes, got {len(self.episodes)}")
        for i, ep in enumerate(self.episodes):
            for key in ("S_ep", "PER_ep", "id"):
                if key not in ep.meta:
                    raise ValueError(f"episodes[{i}].meta lacks {key!r}")

    def split(self, well_fraction: float) -> tuple[list[int], list[int]]:
        """Indices of T_well (best S_ep first) and T_poor (worst S_ep first)."""
        if not 0.0 < well_fraction <= 0.5:
            raise ValueError(f"well_fraction must be in (0, 0.5], got {well_fraction!r}")
        s = np.array([float(ep.meta["S_ep"]) for ep in self.episodes])
        order = np.argsort(-s, kind="stable")
        # capped at half the bank so that T_well and T_poor never share an episode
        n = max(1, min(len(s) // 2, int(round(well_fraction * len(s)))))
        return [int(i) for i in order[:n]], [int(i) for i in order[::-1][:n]]

    def check_steps(self, per_episode: int = 1) -> list[StepRecord]:
        """A few real step records (the first ``per_episode`` of every episode) for the loader's child run."""
        return [ep.step(t) for ep in self.episodes for t in range(min(per_episode, len(ep)))]


def component_contributions(reward: Any, episode: EpisodeRecord) -> tuple[float, dict[str, float]]:
    """G(tau|R) and each component's additive share of it (keys ``global:<name>`` / ``local:<name>``)."""
    scores = reward.score_episode(episode)
    n_uavs = scores.rewards.shape[1]
    shares = {f"global:{k}": float(scores.weights["global"][k] * np.sum(v)) for k, v in scores.global_terms.items()}
    shares.update({f"local:{k}": float(scores.weights["local"][k] * np.sum(v) / n_uavs)
                   for k, v in scores.local_terms.items()})
    return scores.cooperative_return, shares


@dataclass(frozen=True)
class RlacResult:
    """The verdict of Eq. (RLAC) and the data logic feedback is rendered from."""

    passed: bool
    well_min: float
    poor_max: float
    returns: tuple[float, ...]
    """G(tau|R) for every bank episode, in bank order"""
    well: tuple[int, ...]
    poor: tuple[int, ...]
    well_worst: int
    """bank index of the lowest-return T_well episode"""
    poor_best: int
    """bank index of the highest-return T_poor episode"""
    well_shares: Mapping[str, float]
    poor_shares: Mapping[str, float]

    @property
    def margin(self) -> float:
        """min_well G - max_poor G (> 0 passes)."""
        return self.well_min - self.poor_max

    def to_json(self) -> dict[str, Any]:
        return {"passed": self.passed, "well_min": self.well_min, "poor_max": self.poor_max, "margin": self.margin,
                "returns": list(self.returns), "well": list(self.well), "poor": list(self.poor),
                "well_worst": self.well_worst, "poor_best": self.poor_best,
                "well_shares": dict(self.well_shares), "poor_shares": dict(self.poor_shares)}


def rlac_check(reward: Any, bank: EpisodeBank, well_fraction: float) -> RlacResult:
    """Eq. (RLAC) for ``reward`` (a HybridReward) on ``bank``."""
    well, poor = bank.split(well_fraction)
    returns = [float(reward.episode_return(ep)) for ep in bank.episodes]
    well_worst = min(well, key=lambda i: returns[i])
    poor_best = max(poor, key=lambda i: returns[i])
    _, well_shares = component_contributions(reward, bank.episodes[well_worst])
    _, poor_shares = component_contributions(reward, bank.episodes[poor_best])
    passed = bool(returns[well_worst] > returns[poor_best])  # Eq. (RLAC)
    return RlacResult(passed=passed, well_min=returns[well_worst], poor_max=returns[poor_best],
                      returns=tuple(returns), well=tuple(well), poor=tuple(poor), well_worst=well_worst,
                      poor_best=poor_best, well_shares=well_shares, poor_shares=poor_shares)


@dataclass(frozen=True)
class ScreenResult:
    """Executability (and, when run, RLAC) of one candidate."""

    executable: bool
    stage: str | None = None
    """where it failed: the extractor's or the loader's stage, or "bank" (failed on a logged episode)"""
    reason: str | None = None
    line: int | None = None
    rlac: RlacResult | None = None

    @property
    def passed(self) -> bool:
        """Executable and (when RLAC ran) aligned."""
        return self.executable and (self.rlac is None or self.rlac.passed)

    def to_json(self) -> dict[str, Any]:
        return {"executable": self.executable, "stage": self.stage, "reason": self.reason, "line": self.line,
                "rlac": None if self.rlac is None else self.rlac.to_json(), "passed": self.passed}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> ScreenResult:
        rlac = data.get("rlac")
        return cls(executable=data["executable"], stage=data["stage"], reason=data["reason"], line=data["line"],
                   rlac=None if rlac is None else RlacResult(
                       passed=rlac["passed"], well_min=rlac["well_min"], poor_max=rlac["poor_max"],
                       returns=tuple(rlac["returns"]), well=tuple(rlac["well"]), poor=tuple(rlac["poor"]),
                       well_worst=rlac["well_worst"], poor_best=rlac["poor_best"],
                       well_shares=rlac["well_shares"], poor_shares=rlac["poor_shares"]))


def screen_candidate(code: str, name: str, bank: EpisodeBank | None, well_fraction: float,
                     run_rlac: bool = True, check_records: Sequence[StepRecord] | None = None) -> ScreenResult:
    """Load ``code`` with the reward loader, then (``run_rlac``) apply Eq. (RLAC) on ``bank``.

    Without RLAC (EUREKA) an executable candidate still has to score the bank's episodes when a bank
    is given, so that training never meets a reward that fails on real records.
    """
    from lere.rewards.hybrid import RewardEvaluationError
    from lere.rewards.loader import load_reward
    from lere.rewards.screening import RewardRejected

    try:
        reward = load_reward(code, name=name, check_records=check_records)
    except RewardRejected as exc:
        return ScreenResult(False, exc.stage, exc.reason, exc.line)
    if bank is None:
        if run_rlac:
            raise ValueError("bank: RLAC needs an episode bank")
        return ScreenResult(True)
    try:
        if not run_rlac:
            for ep in bank.episodes:
                reward.episode_return(ep)
            return ScreenResult(True)
        result = rlac_check(reward, bank, well_fraction)
    except RewardEvaluationError as exc:
        return ScreenResult(False, "bank", str(exc))
    if not all(math.isfinite(r) for r in result.returns):
        return ScreenResult(False, "bank", "non-finite cooperative return on a logged episode")
    return ScreenResult(True, rlac=result)
