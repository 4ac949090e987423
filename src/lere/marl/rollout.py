"""The one episode loop and the seeding every trainer shares.

Training (:mod:`lere.marl.trainer`, relabelled or not), evaluation (:mod:`lere.marl.evaluation`), the RLAC
bank and the oracle all step the env through :func:`run_episode`, so the order of act, step and bookkeeping, and
with it every random draw, is the same everywhere. The rollout, not the env, applies the reward: the env's ``step_record`` is physics
and radio, and :func:`lere.rewards.score_step` scores its record with the reward the caller gives (the
env's own ``reward`` when none is given). The seeding helpers are what makes a group of one candidate reproduce an
independent training run exactly (docs/design.md "Conventions").
"""

from __future__ import annotations

import random
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lere.env.uav_env import step_info
from lere.rewards import score_step, score_steps

__all__ = ["Transition", "Rollout", "run_episode", "run_episodes_batched", "run_policy_episode", "episode_seed",
           "seed_everything", "buffer_rng", "periodic_test_seeds"]

_EPISODE_STREAM = 0x7EA1  # keeps training-episode seeds apart from the small integers of the test seeds
_BUFFER_STREAM = 2


@dataclass(frozen=True)
class Transition:
    """One slot as the rollout saw it (``t``: the slot's index in the episode)."""

    t: int
    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    done: bool
    info: dict[str, Any]


@dataclass(frozen=True)
class Rollout:
    """What one episode left: its slot count, ``env.episode_metrics()`` and the time spent in the env's physics
    and radio (``step_record``; the reward is not counted)."""

    slots: int
    metrics: dict[str, float]
    env_seconds: float


def _steps(step: Callable[[np.ndarray], tuple[Any, ...]], act: Callable[[np.ndarray], np.ndarray], obs: np.ndarray,
           record: Callable[[int, np.ndarray, np.ndarray, tuple[Any, ...]], bool]) -> tuple[int, float]:
    """The loop both episode runners share: ``act(obs)``, ``step(actions)`` (the env's ``step_record(s)``),
    ``record(t, obs, actions, step result)`` (which scores it and says whether the episode ended), until
    it ends. Returns the slot count and the time spent in ``step``."""
    env_seconds = 0.0
    t = 0
    done = False
    while not done:
        actions = act(obs)
        t0 = time.perf_counter()
        result = step(actions)
        env_seconds += time.perf_counter() - t0
        done = record(t, obs, actions, result)
        obs = result[0]
        t += 1
    return t, env_seconds


def run_episode(env: Any, act: Callable[[np.ndarray], np.ndarray], seed: int | None = None,
                on_step: Callable[[Transition], Any] | None = None,
                on_reset: Callable[[Any], Any] | None = None, reward: Any = None) -> Rollout:
    """Reset ``env`` with ``seed``, call ``on_reset(env)``, then until the time limit: ``act(obs)``, step,
    score the step record with ``reward`` (None: ``env.reward``), ``on_step(transition)``; the
    transition's ``info`` is ``step_arrays``'s. Episodes end only by truncation after T slots, so every
    transition bootstraps."""
    reward = env.reward if reward is None else reward
    obs = env.reset_arrays(seed=seed)
    if on_reset is not None:
        on_reset(env)

    def record(t: int, obs: np.ndarray, actions: np.ndarray, result: tuple[Any, ...]) -> bool:
        next_obs, step_record, done = result
        if on_step is not None:
            rewards, breakdown = score_step(reward, step_record)
            on_step(Transition(t, obs, actions, rewards, next_obs, done, step_info(step_record, breakdown)))
        return done

    slots, env_seconds = _steps(env.step_record, act, obs, record)
    return Rollout(slots=slots, metrics=env.episode_metrics(), env_seconds=env_seconds)


def run_episodes_batched(vec: Any, act: Callable[[np.ndarray], np.ndarray], seeds: Sequence[int | None] | None,
                         on_step: Callable[[int, Transition], Any] | None = None,
                         on_reset: Callable[[Any], Any] | None = None, reward: Any = None) -> list[Rollout]:
    """:func:`run_episode` for the E episodes of a ``UavCellFreeVecEnv`` at once: reset with ``seeds``,
    ``on_reset(vec)``, then ``act(obs (E,M,O)) -> (E,M,A)``, step, score and ``on_step(e, transition)``
    for e = 0..E-1; per sub-environment the same order of act, step and bookkeeping as alone. Each
    Rollout's ``env_seconds`` is its share (1/E) of the batched steps' time."""
    reward = vec.reward if reward is None else reward
    obs = vec.reset_arrays(seeds)
    if on_reset is not None:
        on_reset(vec)

    def record(t: int, obs: np.ndarray, actions: np.ndarray, result: tuple[Any, ...]) -> bool:
        next_obs, records, dones = result
        if on_step is not None:
            # all E records in one call (one round trip to a sandboxed reward's worker); scoring is pure
            for e, (step_record, (rewards, breakdown)) in enumerate(zip(records, score_steps(reward, records))):
                on_step(e, Transition(t, obs[e], actions[e], rewards, next_obs[e], bool(dones[e]),
                                      step_info(step_record, breakdown)))
        return bool(dones.all())  # truncation after T slots: all sub-episodes end together

    slots, env_seconds = _steps(vec.step_records, act, obs, record)
    return [Rollout(slots=slots, metrics=m, env_seconds=env_seconds / vec.num_envs) for m in vec.episode_metrics()]


def run_policy_episode(env: Any, policy: Any, seed: int | None = None,
                       on_step: Callable[[Transition], Any] | None = None, reward: Any = None) -> Rollout:
    """:func:`run_episode` for a :class:`lere.env.Policy` (``reset(env)``, ``act(obs, env)``)."""
    return run_episode(env, lambda obs: policy.act(obs, env), seed, on_step=on_step, on_reset=policy.reset,
                       reward=reward)


def episode_seed(seed: int, episode: int) -> int:
    """Env seed of training episode ``episode`` of a run seeded ``seed``."""
    return int(np.random.SeedSequence([seed, _EPISODE_STREAM, episode]).generate_state(1, dtype=np.uint32)[0])


def seed_everything(seed: int, threads: int | None = 1) -> None:
    """Seed python's and torch's global generators for a training run; ``threads`` sets torch's (None: leave it)."""
    import torch

    random.seed(seed)
    torch.manual_seed(seed)
    if threads is not None:
        torch.set_num_threads(threads)


def buffer_rng(seed: int) -> np.random.Generator:
    """The replay buffer's sampling generator of a run seeded ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), _BUFFER_STREAM]))


def periodic_test_seeds(config: Any, seeds: Sequence[int] | None = None) -> tuple[int, ...]:
    """The periodic-evaluation test seeds: ``seeds`` when given, else ``eval_episodes`` seeds from
    ``config.eval_seed`` (a ``MaddpgConfig``)."""
    if seeds is None:
        return tuple(range(config.eval_seed, config.eval_seed + config.eval_episodes))
    return tuple(int(s) for s in seeds)
