"""Per-episode statistics of a reward's components and of the UAVs' state: the typed object macro feedback reads.

Every slot, :class:`EpisodeTermStats` adds the per-agent rewards, the reward's breakdown (its global and
local components) and the per-UAV state metrics of the step record (:data:`STATE_METRICS`, read from the
record itself, not from the reward). :meth:`EpisodeTermStats.summary` reduces the episode to a
:class:`TermStatistics`: the cooperative return and, for every component and metric, the per-agent mean
over slots reduced to its mean and variance across agents (a global term is the same for every agent, so
its variance is 0). The flat keys of the metrics files (``return``, ``return_var``,
``global/<name>/mean|var``, ``local/<name>/mean|var``, ``metric/<name>/mean|var``) are its serialisation,
written by :meth:`TermStatistics.to_row` and read back by :meth:`TermStatistics.from_row` only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lere.record import StepRecord
from lere.rewards.components import local_se_share

__all__ = ["Moments", "TermStatistics", "EpisodeTermStats", "STATE_METRICS", "state_metrics"]

STATE_METRICS: tuple[str, ...] = ("PER", "position_error", "speed", "SE_share")
"""the per-UAV state variables shown beside the reward components (macro and micro feedback)"""

_KINDS = ("global", "local")


def state_metrics(record: StepRecord) -> dict[str, np.ndarray]:
    """The :data:`STATE_METRICS` of one slot, each (M,)."""
    return {"PER": record.per, "position_error": record.position_error, "speed": record.speed,
            "SE_share": local_se_share(record)}


@dataclass(frozen=True)
class Moments:
    """Mean and variance across agents of a per-agent quantity."""

    mean: float
    var: float

    @classmethod
    def of(cls, per_agent: np.ndarray) -> Moments:
        return cls(float(np.mean(per_agent)), float(np.var(per_agent)))


@dataclass(frozen=True)
class TermStatistics:
    """One episode under a reward (or the average of several, :meth:`average`)."""

    agent_return: Moments
    """the agents' returns sum_t r_m: mean (the cooperative return) and variance across agents"""
    components: Mapping[tuple[str, str], Moments]
    """(kind, name) -> the component's per-agent mean over slots, across agents; kind 'global' or 'local'"""
    metrics: Mapping[str, Moments]
    """state metric name (:data:`STATE_METRICS`) -> its per-agent mean over slots, across agents"""

    @property
    def cooperative_return(self) -> float:
        return self.agent_return.mean

    def to_row(self) -> dict[str, float]:
        """The flat keys of the metrics files."""
        row = {"return": self.agent_return.mean, "return_var": self.agent_return.var}
        for (kind, name), m in self.components.items():
            row[f"{kind}/{name}/mean"], row[f"{kind}/{name}/var"] = m.mean, m.var
        for name, m in self.metrics.items():
            row[f"metric/{name}/mean"], row[f"metric/{name}/var"] = m.mean, m.var
        return row

    @classmethod
    def from_row(cls, row: Mapping[str, Any]) -> TermStatistics:
        """The statistics in a row written by :meth:`to_row` (other keys, e.g. S_ep, are ignored)."""
        if "return" not in row:
            raise ValueError(f"row has no 'return' key: not a TermStatistics row (keys: {sorted(row)[:8]})")
        components: dict[tuple[str, str], Moments] = {}
        metrics: dict[str, Moments] = {}
        for key, value in row.items():
            parts = key.split("/")
            if len(parts) != 3 or parts[2] != "mean" or parts[0] not in (*_KINDS, "metric"):
                continue
            moments = Moments(float(value), float(row.get(f"{parts[0]}/{parts[1]}/var", 0.0)))
            if parts[0] == "metric":
                metrics[parts[1]] = moments
            elif parts[1].startswith("metric:"):  # rows stored before the metrics had their own kind
                metrics[parts[1].split(":", 1)[1]] = moments
            else:
                components[(parts[0], parts[1])] = moments
        return cls(Moments(float(row["return"]), float(row.get("return_var", 0.0))), components, metrics)

    @classmethod
    def average(cls, stats: Sequence[TermStatistics]) -> TermStatistics:
        """The mean over episodes of every mean and every variance (the periodic evaluations' reduction)."""
        if not stats:
            raise ValueError("stats: average needs at least one TermStatistics")

        def mean(items: Sequence[Moments]) -> Moments:
            return Moments(float(np.mean([m.mean for m in items])), float(np.mean([m.var for m in items])))

        return cls(mean([s.agent_return for s in stats]),
                   {k: mean([s.components[k] for s in stats]) for k in stats[0].components},
                   {k: mean([s.metrics[k] for s in stats]) for k in stats[0].metrics})


class EpisodeTermStats:
    """Accumulates one episode's per-agent rewards, reward components and state metrics, slot by slot."""

    def __init__(self, n_agents: int) -> None:
        self.n_agents = n_agents
        self.returns = np.zeros(n_agents)
        self.sums: dict[tuple[str, str], np.ndarray] = {}
        self.metric_sums: dict[str, np.ndarray] = {}
        self.slots = 0

    def add(self, rewards: np.ndarray, breakdown: Any, record: StepRecord) -> None:
        """One slot: the rewards (M,), the reward's breakdown and the step record it scored."""
        self.returns += np.asarray(rewards, dtype=np.float64)
        for kind, terms in zip(_KINDS, (breakdown.global_terms, breakdown.local_terms)):
            for name, value in terms.items():
                arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (self.n_agents,))
                self.sums[(kind, name)] = self.sums.get((kind, name), 0.0) + arr
        for name, value in state_metrics(record).items():
            self.metric_sums[name] = self.metric_sums.get(name, 0.0) + np.asarray(value, dtype=np.float64)
        self.slots += 1

    def summary(self) -> TermStatistics:
        if self.slots == 0:
            raise ValueError("no slot was recorded in this episode")
        return TermStatistics(Moments.of(self.returns),
                              {k: Moments.of(total / self.slots) for k, total in self.sums.items()},
                              {k: Moments.of(total / self.slots) for k, total in self.metric_sums.items()})
