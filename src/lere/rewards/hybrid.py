"""The hybrid reward template r_m = sum_i wg_i G_i + sum_j wl_j L_jm, keeping every component per agent.

A :class:`HybridReward` wraps screened reward code: the code returns the component values, the engine
applies the weights (:meth:`HybridReward.combine`, which also bounds every value by
:data:`~lere.rewards.screening.MAX_REWARD`), so feedback (macro, micro, RLAC) sees each term separately.
This class evaluates in-process (the project's own rewards, :func:`lere.rewards.get_reward`); loaded reward
code is a :class:`lere.rewards.SandboxedReward`, the same interface evaluated in a worker process.

Every evaluation runs under a per-step wall-clock limit (:data:`STEP_TIME_LIMIT_S`; in-process a SIGALRM
timer in the main thread, in the worker its timer and the parent's deadline): screening runs the code on a
few records only, so code that loops after many calls (a call counter in a module-level list) passes it.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from lere.record import EpisodeRecord, StepRecord
from lere.rewards.reward_context import RewardContext
from lere.rewards.screening import (
    MAX_REWARD,
    RewardRejected,
    check_magnitudes,
    check_terms,
    exec_restricted,
    screen_static,
)

__all__ = ["HybridReward", "RewardBreakdown", "EpisodeScores", "RewardEvaluationError", "STEP_TIME_LIMIT_S",
           "score_step", "score_steps"]

Weights = Mapping[str, Mapping[str, float]]

STEP_TIME_LIMIT_S = 5.0
"""wall-clock limit of one step's reward evaluation [s]; the built-in rewards take well under 1 ms"""


class RewardEvaluationError(ValueError):
    """A loaded reward raised, returned invalid values or overran :data:`STEP_TIME_LIMIT_S` on a record it
    had not been screened on."""


class _StepTimeLimit(BaseException):
    """Raised by the step timer; not an Exception, so reward code (which may not name BaseException) cannot
    swallow it."""


def _on_step_alarm(signum: int, frame: Any) -> None:
    raise _StepTimeLimit


@contextmanager
def _step_time_limit(seconds: float) -> Iterator[None]:
    """Raise :class:`_StepTimeLimit` in the block after ``seconds``; an outer SIGALRM timer (pytest-timeout's)
    is put back with its remaining time. Signals reach only the main thread, and a handler installed from C
    (``getsignal`` None) cannot be restored: no limit there."""
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGALRM) is None:
        yield
        return
    previous = signal.signal(signal.SIGALRM, _on_step_alarm)
    outer_delay, outer_interval = signal.setitimer(signal.ITIMER_REAL, seconds)
    started = time.monotonic()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)
        if outer_delay > 0.0:
            left = outer_delay - (time.monotonic() - started)
            signal.setitimer(signal.ITIMER_REAL, max(left, 1e-6), outer_interval)


@dataclass(frozen=True)
class RewardBreakdown:
    """One step scored: the per-agent totals and every component."""

    total: np.ndarray
    """(M,) r_m = sum_i wg_i G_i + sum_j wl_j L_jm"""
    global_terms: Mapping[str, float]
    """G_i: global component values (unweighted)"""
    local_terms: Mapping[str, np.ndarray]
    """L_jm: local component values (unweighted), each (M,)"""
    weights: Weights
    """{'global': {name: wg}, 'local': {name: wl}}"""

    @property
    def global_total(self) -> float:
        """sum_i wg_i G_i (the part every agent shares)"""
        return sum(self.weights["global"][k] * v for k, v in self.global_terms.items())


@dataclass(frozen=True)
class EpisodeScores:
    """A logged episode re-scored under one reward: the rewards and every component, stacked over slots."""

    rewards: np.ndarray
    """(T, M) r_m[t]"""
    global_terms: Mapping[str, np.ndarray]
    """name -> (T,) G_i[t]"""
    local_terms: Mapping[str, np.ndarray]
    """name -> (T, M) L_jm[t]"""
    weights: Weights

    @property
    def cooperative_return(self) -> float:
        """G(tau|R) = 1/M sum_m sum_t r_m[t] (Eq. RLAC)"""
        return float(self.rewards.sum() / self.rewards.shape[1])


def score_step(reward: Any, record: StepRecord) -> tuple[np.ndarray, Any]:
    """``reward.evaluate(record)`` checked: the per-agent rewards (M,) float64 (a copy) and the breakdown.

    Any object with ``evaluate(record)`` returning a ``.total`` of shape (M,) is a reward; a total of another
    shape, or with NaN / inf, raises ValueError naming the reward."""
    return _checked(reward, record, reward.evaluate(record))


def score_steps(reward: Any, records: Sequence[StepRecord]) -> list[tuple[np.ndarray, Any]]:
    """:func:`score_step` of each record; a reward with ``evaluate_many`` (a sandboxed one: one round trip to
    its worker for all of them) scores them at once."""
    many = getattr(reward, "evaluate_many", None)
    breakdowns = many(records) if many is not None else [reward.evaluate(record) for record in records]
    return [_checked(reward, record, b) for record, b in zip(records, breakdowns)]


def _checked(reward: Any, record: StepRecord, breakdown: Any) -> tuple[np.ndarray, Any]:
    rewards = np.array(breakdown.total, dtype=np.float64)
    n_agents = record.q_act.shape[0]
    if rewards.shape != (n_agents,) or not np.all(np.isfinite(rewards)):
        raise ValueError(f"reward {getattr(reward, 'name', type(reward).__name__)!r} returned total of shape "
                         f"{rewards.shape} (finite: {bool(np.all(np.isfinite(rewards)))}); expected finite ({n_agents},)")
    return rewards, breakdown


def _freeze_weights(weights: Mapping[str, Mapping[str, float]]) -> Weights:
    return MappingProxyType({part: MappingProxyType({k: float(v) for k, v in weights[part].items()})
                             for part in ("global", "local")})


class HybridReward:
    """A screened reward: ``name``, ``source`` (code text), ``weights``; scores step records and episodes.

    Build one with :func:`lere.rewards.load_reward` (or :func:`lere.rewards.get_reward`); the constructor
    trusts ``global_fn`` / ``local_fn``.
    """

    def __init__(self, name: str, source: str, weights: Mapping[str, Mapping[str, float]],
                 global_fn: Callable[[Any], Any], local_fn: Callable[[Any], Any]) -> None:
        if not isinstance(name, str) or not name:
            raise ValueError(f"name must be a non-empty string, got {name!r}")
        self._name = name
        self._source = source
        self._weights = _freeze_weights(weights)
        self._wg = tuple(self._weights["global"].items())
        self._wl = tuple(self._weights["local"].items())
        self._wl_vec = np.array([w for _, w in self._wl])
        self._global_fn = global_fn
        self._local_fn = local_fn

    @property
    def name(self) -> str:
        """the reward's name (a NAMED_REWARDS key, or the one given to load_reward)"""
        return self._name

    @property
    def source(self) -> str:
        """the reward code text it was loaded from"""
        return self._source

    @property
    def weights(self) -> Weights:
        """read-only {'global': {name: wg}, 'local': {name: wl}}"""
        return self._weights

    def __reduce__(self) -> tuple[Any, ...]:
        # Functions made by exec do not pickle; a worker process rebuilds them from the screened source.
        return (_restore, (self._name, self._source))

    def __repr__(self) -> str:
        return f"HybridReward({self._name!r}, global={dict(self._wg)}, local={dict(self._wl)})"

    def combine(self, global_out: Any, local_out: Any, n_uavs: int
                ) -> tuple[np.ndarray, dict[str, float], dict[str, np.ndarray]]:
        """(total (M,), global terms, local terms) from the outputs of ``global_terms`` / ``local_terms``;
        RewardRejected (stage ``output``) on bad values, or on any value or total outside
        [-MAX_REWARD, MAX_REWARD] (docs/design.md "Reward sandbox")."""
        g, loc = check_terms(global_out, local_out, self._weights, n_uavs, finite=False)
        # Eq. (hybrid template): r_m = sum_i wg_i G_i + sum_j wl_j L_jm
        shared = 0.0
        for k, w in self._wg:
            shared += w * g[k]
        if self._wl:  # one (L,) @ (L, M) product: a tenth of the cost of L scaled adds at M = 4
            stacked = np.array([loc[k] for k, _ in self._wl])
            total = self._wl_vec @ stacked + shared
            in_range = bool((np.abs(stacked) <= MAX_REWARD).all())
        else:
            total = np.full(n_uavs, shared)
            in_range = True
        # a comparison with NaN is False, so this also rejects non-finite values
        in_range = in_range and all(abs(v) <= MAX_REWARD for v in g.values())
        if not (in_range and (np.abs(total) <= MAX_REWARD).all()):
            check_terms(g, loc, self._weights, n_uavs)  # names a non-finite component
            check_magnitudes(g, loc, total)  # names one out of range
        return total, g, loc

    def compute(self, ctx: RewardContext) -> tuple[np.ndarray, dict[str, float], dict[str, np.ndarray]]:
        """:meth:`combine` of the reward code's outputs on ``ctx``, without a time limit or error mapping."""
        return self.combine(self._global_fn(ctx), self._local_fn(ctx), ctx.M)

    def _scores(self, ctx: RewardContext, limit_s: float | None
                ) -> tuple[np.ndarray, dict[str, float], dict[str, np.ndarray]]:
        """(total (M,), global terms, local terms) of one step under a ``limit_s`` timer (None: the caller's);
        RewardEvaluationError on bad code or values."""
        try:
            with _step_time_limit(limit_s) if limit_s is not None else contextlib.nullcontext():
                global_out, local_out = self._global_fn(ctx), self._local_fn(ctx)
            total, g, loc = self.combine(global_out, local_out, ctx.M)
        except _StepTimeLimit:
            raise RewardEvaluationError(f"reward {self._name!r} at slot t={ctx.t}: did not return within "
                                        f"{STEP_TIME_LIMIT_S:g} s per step and was stopped (does it loop after "
                                        "some number of calls?)") from None
        except RewardRejected as exc:
            raise RewardEvaluationError(f"reward {self._name!r} at slot t={ctx.t}: {exc.reason}") from None
        except Exception as exc:  # generated code may fail on a record screening never showed it
            frames = [f for f in traceback.extract_tb(exc.__traceback__) if f.filename == "<reward>"]
            where = f" (line {frames[-1].lineno})" if frames else ""
            raise RewardEvaluationError(f"reward {self._name!r} at slot t={ctx.t}{where}: "
                                        f"{type(exc).__name__}: {exc}") from exc
        return total, g, loc

    def evaluate(self, record: StepRecord) -> RewardBreakdown:
        """Score one step: r_m for every UAV and each component (raises RewardEvaluationError on bad values)."""
        total, g, loc = self._scores(RewardContext.from_record(record), STEP_TIME_LIMIT_S)
        total.setflags(write=False)
        return RewardBreakdown(total=total, global_terms=g, local_terms=loc, weights=self._weights)

    def evaluate_many(self, records: Sequence[StepRecord]) -> list[RewardBreakdown]:
        """:meth:`evaluate` of each record (one slot of several episodes)."""
        return [self.evaluate(record) for record in records]

    def score_episode(self, episode: EpisodeRecord) -> EpisodeScores:
        """Re-score a logged episode: (T, M) rewards, (T,) global and (T, M) local component arrays."""
        if not isinstance(episode, EpisodeRecord):
            raise ValueError(f"episode must be an EpisodeRecord, got {type(episode).__name__}")
        n_slots = len(episode)
        n_uavs = int(episode.arrays["q_act"].shape[1])
        rewards = np.empty((n_slots, n_uavs))
        gl = {k: np.empty(n_slots) for k, _ in self._wg}
        lo = {k: np.empty((n_slots, n_uavs)) for k, _ in self._wl}
        # one timer for the whole episode: arming it per slot would cost more than many rewards take
        try:
            with _step_time_limit(STEP_TIME_LIMIT_S * n_slots):
                for t in range(n_slots):
                    rewards[t], g, loc = self._scores(RewardContext.from_episode_arrays(episode.arrays, t), None)
                    for k in gl:
                        gl[k][t] = g[k]
                    for k in lo:
                        lo[k][t] = loc[k]
        except _StepTimeLimit:  # fired between two slots' reward calls
            raise RewardEvaluationError(f"reward {self._name!r}: scoring {n_slots} slots took more than "
                                        f"{STEP_TIME_LIMIT_S:g} s per step and was stopped") from None
        return EpisodeScores(rewards=rewards, global_terms=gl, local_terms=lo, weights=self._weights)

    def episode_return(self, episode: EpisodeRecord) -> float:
        """The cooperative return G(tau|R) = 1/M sum_m sum_t r_m[t] of Eq. (RLAC)."""
        return self.score_episode(episode).cooperative_return


def _restore(name: str, source: str) -> HybridReward:
    """Unpickling: re-run the static stages (cheap) and the restricted execution of already-screened code."""
    screened = screen_static(source)
    global_fn, local_fn = exec_restricted(screened.code)
    return HybridReward(name, screened.code, screened.weights, global_fn, local_fn)
