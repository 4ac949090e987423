"""E episodes of :class:`~lere.env.uav_env.UavCellFreeEnv` stepped together (docs/design.md "Batched environment").

``UavCellFreeVecEnv`` holds E sub-environments (``envs``, each a full ``UavCellFreeEnv``) and runs
every slot's two expensive parts once for all of them: the flight of the E*M UAVs in one call of the
flight kernel and the channel statistics of the E geometries in one ``channel_statistics_batch``.
Everything else (action mapping, step record, observations, bookkeeping) is the
sub-environment's own code, called through the phases its ``reset_arrays`` / ``step_record`` are made
of. Each sub-environment keeps the random streams it would have alone (its own seed sequence; its
flight disturbances drawn from its own stream; its radio draws from its own generator, in the chunks
a lone call uses), so sub-environment e of a batch reset with seed s runs exactly the episode that
``UavCellFreeEnv`` runs with seed s.

Conventions (Gymnasium's vector API, arrays stacked on a leading env axis): ``reset_arrays(seeds)``
-> obs (E, M, O); ``step_records(actions (E, M, 3+K))`` -> obs (E, M, O), the E step records, done (E,)
(physics and radio only, as ``UavCellFreeEnv.step_record``); ``step_arrays(actions)`` -> obs, rewards
(E, M), done, info, the records scored with the env's ``reward``. ``info`` is a tuple of E dicts,
sub-environment e's ``step_arrays`` info (step records and reward terms are objects, which do not stack). Episodes end only by truncation after T slots, so all
E end together; there is no autoreset: call ``reset_arrays`` again.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from lere.config import ScenarioConfig, is_integer
from lere.env.uav_env import UavCellFreeEnv, step_info
from lere.flight import QuadState, draw_disturbances, execute_fm, execute_im
from lere.radio import channel_statistics_batch
from lere.record import StepRecord
from lere.rewards import score_steps

__all__ = ["UavCellFreeVecEnv"]


class UavCellFreeVecEnv:
    """``num_envs`` independent :class:`UavCellFreeEnv` episodes per step; the other parameters are
    those of ``UavCellFreeEnv`` and apply to every sub-environment (one ``reward`` object serves all:
    a reward is a function of the step record)."""

    def __init__(self, config: ScenarioConfig | None = None, motion: str = "fm", num_envs: int = 1,
                 reward: Any = None, realizations: int | None = None, keep_records: bool = False) -> None:
        if not is_integer(num_envs, 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        first = UavCellFreeEnv(config, motion=motion, reward=reward, realizations=realizations,
                               keep_records=keep_records)
        self.envs: tuple[UavCellFreeEnv, ...] = (first, *(
            UavCellFreeEnv(first.config, motion=motion, reward=first.reward, realizations=first.realizations,
                           keep_records=keep_records) for _ in range(int(num_envs) - 1)))
        """the sub-environments: per-episode state (``uav_positions``, ``ue_order``, ``episode_record``...)"""
        self.num_envs = int(num_envs)
        self.config = first.config
        self.motion = motion
        self.reward = first.reward
        self.realizations = first.realizations
        self.n_agents, self.obs_dim, self.action_dim = first.n_agents, first.obs_dim, first.action_dim
        self.possible_agents = list(first.possible_agents)
        e, m = self.num_envs, self.n_agents
        self.single_observation_space = first.observation_space(first.possible_agents[0])
        self.single_action_space = first.action_space(first.possible_agents[0])
        self.observation_space = spaces.Box(-np.inf, np.inf, (e, m, self.obs_dim), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (e, m, self.action_dim), dtype=np.float32)
        self._bounds = (np.asarray(self.config.region_low, dtype=np.float64),
                        np.asarray(self.config.region_high, dtype=np.float64))

    def reset_arrays(self, seeds: Sequence[int | None] | None = None,
                     options: Sequence[dict | None] | None = None) -> np.ndarray:
        """Start E episodes; returns the observations (E, M, O) float32.

        ``seeds[e]`` seeds sub-environment e as ``UavCellFreeEnv.reset_arrays(seed=...)`` does (None, or
        ``seeds=None`` for all: the next episode of its current sequence); ``options[e]`` its reset
        options (``options=None``: none).
        """
        seeds = self._per_env("seeds", seeds)
        options = self._per_env("options", options)
        q0 = np.stack([env._start_episode(s, o) for env, s, o in zip(self.envs, seeds, options)])
        stats = self._radio(q0)
        return np.stack([env._first_observation(st) for env, st in zip(self.envs, stats)])

    def step_arrays(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[dict, ...]]:
        """One slot of every episode: ``actions`` (E, M, 3+K) -> (obs (E,M,O) float32, rewards (E,M),
        done (E,), infos: a tuple of E ``UavCellFreeEnv.step_arrays`` info dicts), :meth:`step_records`
        scored with the env's ``reward``."""
        obs, records, done = self.step_records(actions)
        scored = score_steps(self.reward, records)
        return (obs, np.stack([r for r, _ in scored]), done,
                tuple(step_info(record, b) for record, (_, b) in zip(records, scored)))

    def step_records(self, actions: np.ndarray) -> tuple[np.ndarray, tuple[StepRecord, ...], np.ndarray]:
        """One slot of physics and radio for every episode: ``actions`` (E, M, 3+K) -> (obs (E,M,O) float32,
        the E step records, done (E,)). No reward is evaluated."""
        e, m = self.num_envs, self.n_agents
        try:
            arr = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"actions must be a numeric array of shape ({e}, {m}, {self.action_dim}): {exc}") from exc
        if arr.shape != (e, m, self.action_dim):
            raise ValueError(f"actions must have shape (num_envs, M, 3+K) = ({e}, {m}, {self.action_dim}), "
                             f"got {arr.shape}")
        q_tgt = np.concatenate([env._start_slot(a) for env, a in zip(self.envs, arr)])
        states = [env.flight_state for env in self.envs]
        state = QuadState(np.concatenate([s.x for s in states]), np.concatenate([s.rotor for s in states]))
        flight = self.config.flight
        if self.motion == "fm":
            # each sub-environment's disturbances from its own stream, as its lone execute_fm draws them;
            # a FlightDivergenceError names rows e*M + m of the stacked batch
            d_v, d_w = zip(*(draw_disturbances(m, flight, env._flight_rng) for env in self.envs))
            after, _ = execute_fm(state, q_tgt, flight, bounds=self._bounds,
                                  disturbances=(np.concatenate(d_v), np.concatenate(d_w)))
        else:
            after = execute_im(state, q_tgt, flight, bounds=self._bounds)
        stats = self._radio(after.position.reshape(e, m, 3))
        out = [env._finish_slot(QuadState(after.x[i * m:(i + 1) * m], after.rotor[i * m:(i + 1) * m]), st)
               for i, (env, st) in enumerate(zip(self.envs, stats))]
        obs, records, done = zip(*out)
        return np.stack(obs), tuple(records), np.array(done)

    def episode_metrics(self) -> list[dict[str, float]]:
        """Sub-environment e's ``episode_metrics()`` (``S_ep``, ``PER_ep``) at index e."""
        return [env.episode_metrics() for env in self.envs]

    @property
    def t(self) -> int:
        """slots run in the current episodes (the same in all)"""
        return self.envs[0].t

    @property
    def uav_positions(self) -> np.ndarray:
        """(E, M, 3) current realized UAV positions [m] (copy)"""
        return np.stack([env.uav_positions for env in self.envs])

    def close(self) -> None:
        return None

    def _radio(self, uav_pos: np.ndarray) -> list[Any]:
        """The channel statistics of the E geometries, each from its sub-environment's own radio stream."""
        return channel_statistics_batch(uav_pos, np.stack([env.ue_positions for env in self.envs]), self.config.radio,
                                        self.realizations, [env._radio_rng for env in self.envs],
                                        area=tuple(self.config.area_size))

    def _per_env(self, name: str, values: Sequence[Any] | None) -> list[Any]:
        if values is None:
            return [None] * self.num_envs
        if isinstance(values, np.ndarray):
            values = values.tolist()
        if isinstance(values, (str, bytes, dict)) or not isinstance(values, Sequence) \
                or len(values) != self.num_envs:
            raise ValueError(f"{name} must be None or a sequence of num_envs = {self.num_envs} entries, "
                             f"got {values!r}")
        return list(values)
