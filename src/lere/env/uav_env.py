"""``uav_cellfree``: the multi-UAV cell-free massive MIMO deployment task, a PettingZoo ``ParallelEnv`` (Section VI-A).

M UAVs carry the access points of a cell-free massive MIMO network and serve K ground UEs in the downlink. In every
slot each UAV names a target position in the region Q and a downlink power share per UE, flies there (motion
``"fm"``: Algorithm 1, the cascaded controller and rigid-body dynamics over T_f; ``"im"``: put hovering at the
target), and the slot's spectral efficiencies are computed at the positions reached::

    from lere.env import UavCellFreeEnv
    env = UavCellFreeEnv(motion="fm")
    observations, infos = env.reset(seed=0)
    while env.agents:
        actions = {a: env.action_space(a).sample() for a in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)

==================  ================================================================================================
Version             ``ENV_VERSION`` = 3 (``metadata["name"]`` = ``"uav_cellfree_v3"``); history below
API                 parallel (``reset`` / ``step``, dicts keyed by agent); arrays for trainers (``reset_arrays`` /
                    ``step_arrays`` / ``step_record``, agents on axis 0); E episodes at once: ``UavCellFreeVecEnv``
Agents              ``uav_0`` ... ``uav_{M-1}``, M = ``config.n_uavs`` (default 4); all act in every slot
Action space        ``Box(-1, 1, (3 + K,), float32)``, K = ``config.n_ues`` (default 10: 13 entries)
Observation space   ``Box(-inf, inf, (O,), float32)``, O = 18 + 7K + 4(M-1) (default 100); features scaled to O(1)
State               ``state()``: the M observations concatenated, (M O,) (Section VI-B's xi)
Episode             T = ``config.episode_length`` slots (default 100), then every agent is truncated; no termination
==================  ================================================================================================

Actions
-------
Agent m's action is ``[a_q (3), a_rho (K)]`` (:mod:`lere.env.actions`). ``a_q`` names the target:
``position_action = "displacement"`` (default) moves from the realized position, ``q_tgt = clip(q_act + a_q dq_max,
Q)`` with ``dq_max = max_displacement`` (50, 50, 15) m; ``"absolute"`` names a point, ``q_tgt = Q_low + (a_q + 1) / 2
(Q_high - Q_low)``. Entry j of ``a_rho`` is for UE ``env.ue_order[m, j]`` (strongest large-scale gain first with
``ue_order = "gain"``, the default; UE index order with ``"index"``), and ``rho_mk = sigmoid(c a_mk) / max(1,
sum_k sigmoid(c a_mk))``, ``c = power_action_gain`` (5), so each UAV's shares sum to at most 1. Entries outside
[-1, 1] are clipped (exploration noise is the policy's business); NaN/inf, a wrong shape and (dict API) a missing or
unknown agent key raise ``ValueError`` naming the agent.

Observations
------------
Agent m's vector, block by block (``lere.env.observation.observation_layout(config)`` gives the slices; how each
block is normalised and ordered is in :mod:`lere.env.observation`). Everything is as at the end of the previous
slot; at reset, the initial state with the channel statistics at the initial positions and uniform power 1/K.

===================  =====================  ============  ==========================================================
block                indices                M=4, K=10     content
===================  =====================  ============  ==========================================================
``boundary``         0:6                    0:6           signed distances of q_m to the six faces of Q / extent of Q
``position``         6:9                    6:9           (q_m - Q_low) / (Q_high - Q_low)
``velocity``         9:12                   9:12          v_m / max_speed_xy
``attitude``         12:15                  12:15         roll, pitch, yaw wrapped to [-pi, pi), / pi
``omega``            15:18                  15:18         body rates / pi
``last_rho``         18:18+K                18:28         K rho_mk of the previous slot, per UE
``ue_rel``           18+K:18+4K             28:58         (u_k - q_m) / (ax, ay, z_max), (dx, dy, dz) per UE
``ue_gain``          18+4K:18+5K            58:68         (10 log10 beta_mk + 100) / 20, per UE
``ue_interference``  18+5K:18+6K            68:78         log10(1 + I_k / sigma^2) / 5, per UE
``ue_se``            18+6K:18+7K            78:88         S_k / 5, per UE
``nbr_rel``          18+7K:15+7K+3M         88:97         (q_i - q_m) / (ax, ay, z_max) per other UAV, ascending i
``nbr_overlap``      15+7K+3M:O             97:100        service-share overlap with each other UAV, in [0, 1]
===================  =====================  ============  ==========================================================

The per-UE blocks list the UEs in the agent's own order ``env.ue_order[m]``, the order of its power action. With
``observe_flight_state = False`` velocity, roll, pitch and body rates read 0 (the layout is unchanged).

Rewards
-------
``step`` / ``step_arrays`` score each slot's :class:`lere.record.StepRecord` with the env's ``reward`` (one value per
agent, ``reward.evaluate(record).total``); ``step_record`` returns the record unscored, for callers that score it
themselves (:mod:`lere.marl.rollout`). ``episode_metrics()`` gives S_ep (mean SE over the last ``se_window`` slots)
and PER_ep.

Starting state
--------------
UAVs uniform in Q, at least ``min_separation`` apart, flying horizontally at U(0, ``max_initial_speed``) in a random
direction, level, with random yaw, rotors at hover speed (:mod:`lere.env.initial_state`); UEs uniform in the area at
``radio.ue_height``, a new layout every episode, or with ``ue_layout = "fixed"`` the one layout
:func:`fixed_ue_layout` draws from ``layout_seed``. ``reset(options=...)`` may fix ``ue_positions`` (K,2),
``uav_positions`` (M,3) and ``uav_velocities`` (M,3).

Randomness: one ``numpy.random.SeedSequence`` per env, rebuilt from the seed in ``reset``; each episode spawns a
child that spawns four independent streams (UEs, initial UAV state, flight disturbances, radio Monte Carlo), so IM
and FM runs with the same seed see the same UEs, the same initial states and common radio random numbers.
``reset(seed=None)`` continues with the next episode of the current sequence (a fresh OS-entropy sequence on the
very first reset).

Arguments
---------
``UavCellFreeEnv(config=None, motion="fm", reward=None, realizations=None, keep_records=False)``

- ``config``: a ``ScenarioConfig`` (``ScenarioConfig()`` when None): M, K, the area and Q, T, the action mapping,
  the UE order and layout, the flight (``config.flight``) and radio (``config.radio``) parameters.
- ``motion``: ``"fm"`` (flight execution over T_f) or ``"im"`` (ideal motion).
- ``reward``: an object with ``evaluate(record: StepRecord) -> RewardBreakdown`` (``.total`` (M,)) that ``step`` /
  ``step_arrays`` score each slot with; None: ``lere.rewards.get_reward("lere_opt")``.
- ``realizations``: Monte Carlo channel realizations per slot (None: ``config.radio.realizations``; evaluation
  passes ``config.radio.eval_realizations``).
- ``keep_records``: keep the episode's step records for :meth:`UavCellFreeEnv.episode_record`.

Version history
---------------
``ENV_VERSION`` counts the layouts of what a policy reads and writes: it is bumped whenever the observation or the
action layout changes. A training run records it in ``run.json``, and loading a run of another version fails naming
both (:func:`lere.marl.rundir.load_run_config`). Options whose defaults keep the layout do not bump it; a run's
``config.toml`` records them.

- 3 (commit 833a792): the per-UE blocks and the power action in each agent's own UE order, strongest channel
  first. Since then, without a bump: the options ``observe_flight_state`` and ``position_action``.
- 2 (commit 94ffa44): the attitude wrapped to [-pi, pi) before the division by pi.
- 1 (commit 1c362bb): the first layout, the per-UE blocks and the power action in UE index order.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from lere.config import ScenarioConfig, is_integer
from lere.env.actions import check_actions, check_agent_action, map_position, map_power
from lere.env.initial_state import fixed_ue_layout, initial_state
from lere.env.observation import build_observations, observation_dim, ue_order
from lere.env.reset_options import parse_reset_options
from lere.env.slot_record import slot_record
from lere.flight import QuadState, execute_fm, execute_im
from lere.radio import channel_statistics, downlink_terms
from lere.record import EpisodeRecord, StepRecord
from lere.rewards import get_reward, score_step

__all__ = ["UavCellFreeEnv", "ENV_VERSION", "MOTIONS", "fixed_ue_layout", "step_info"]

ENV_VERSION = 3
"""the layout of the observation and the action (the module docstring's version history); bump it when either changes"""

MOTIONS = ("fm", "im")
"""execution models: finite-horizon flight (FM, Algorithm 1) or ideal motion (IM, q_act = q_tgt)"""

def step_info(record: StepRecord, breakdown: Any) -> dict[str, Any]:
    """The ``info`` of ``step_arrays``: the ``record``, its ``reward_terms`` (the reward's breakdown),
    ``S_dl`` (the slot's mean SE), ``per`` and ``position_error`` (M,)."""
    return {"record": record, "reward_terms": breakdown, "S_dl": record.se_mean, "per": record.per,
            "position_error": record.position_error}


def _plain(value: Any) -> Any:
    """A dataclass, namespace or mapping as nested plain dicts; arrays and numbers left as they are (not copied)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, types.SimpleNamespace):  # a reward may return its breakdown as one
        return {k: _plain(v) for k, v in vars(value).items()}
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


class UavCellFreeEnv(ParallelEnv):
    """M UAV access points serving K ground UEs; agents ``uav_0..uav_{M-1}``, T slots per episode.

    The spaces, the arguments and the version history are the module's docstring.
    """

    metadata = {"name": f"uav_cellfree_v{ENV_VERSION}", "render_modes": [], "is_parallelizable": True}

    def __init__(self, config: ScenarioConfig | None = None, motion: str = "fm", reward: Any = None,
                 realizations: int | None = None, keep_records: bool = False) -> None:
        config = ScenarioConfig() if config is None else config
        if not isinstance(config, ScenarioConfig):
            raise ValueError(f"config must be a ScenarioConfig, got {type(config).__name__}")
        if motion not in MOTIONS:
            raise ValueError(f"motion must be one of {list(MOTIONS)}, got {motion!r}")
        if realizations is None:
            realizations = config.radio.realizations
        if not is_integer(realizations, 1):
            raise ValueError(f"realizations must be an integer >= 1, got {realizations!r}")
        if reward is None:
            reward = get_reward("lere_opt")
        if not callable(getattr(reward, "evaluate", None)):
            raise ValueError(f"reward must provide evaluate(record) -> RewardBreakdown, got {type(reward).__name__}")
        self.config = config
        self.motion = motion
        self.reward = reward
        self.realizations = int(realizations)
        self.keep_records = bool(keep_records)
        self.render_mode = None

        self.n_agents = config.n_uavs
        self.obs_dim = observation_dim(config)
        self.action_dim = 3 + config.n_ues
        self.possible_agents = [f"uav_{i}" for i in range(self.n_agents)]
        self.agents: list[str] = []
        self._obs_space = spaces.Box(-np.inf, np.inf, (self.obs_dim,), dtype=np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (self.action_dim,), dtype=np.float32)
        self.observation_spaces = {a: self._obs_space for a in self.possible_agents}
        self.action_spaces = {a: self._act_space for a in self.possible_agents}
        self.state_space = spaces.Box(-np.inf, np.inf, (self.n_agents * self.obs_dim,), dtype=np.float32)

        self._low = np.asarray(config.region_low, dtype=np.float64)
        self._high = np.asarray(config.region_high, dtype=np.float64)
        self._ue_z = config.radio.ue_height
        self._fixed_layout = fixed_ue_layout(config) if config.ue_layout == "fixed" else None
        self._seed_seq: np.random.SeedSequence | None = None
        self.episode_seed: int | None = None
        """an integer derived from this episode's seed sequence (e.g. a baseline's ``random_state``)"""
        self._t = 0
        self._obs: np.ndarray | None = None
        self._steps: list[StepRecord] = []
        self._se_history: list[float] = []
        self._per_sum = 0.0
        self._per_count = 0

    # ------------------------------------------------------------------------------------------
    # PettingZoo API
    # ------------------------------------------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        obs = self.reset_arrays(seed=seed, options=options)
        return ({a: obs[i] for i, a in enumerate(self.agents)}, {a: {} for a in self.agents})

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("step(): no live agents (the episode ended or reset() was not called)")
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict agent -> array, got {type(actions).__name__}")
        unknown = sorted(set(actions) - set(self.possible_agents), key=str)
        if unknown:
            raise ValueError(f"actions: unknown agent key(s) {unknown}; agents are {self.possible_agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions: missing action for agent(s) {missing}")
        stacked = np.empty((self.n_agents, self.action_dim))
        for i, agent in enumerate(self.possible_agents):
            stacked[i] = self._check_agent_action(agent, actions[agent])
        agents = list(self.agents)
        obs, rewards, done, info = self.step_arrays(stacked)
        observations = {a: obs[i] for i, a in enumerate(agents)}
        reward_d = {a: float(rewards[i]) for i, a in enumerate(agents)}
        terminations = {a: False for a in agents}
        truncations = {a: done for a in agents}
        # PettingZoo's infos are plain data (dicts of arrays and numbers), which its checks compare field by field;
        # the dataclasses themselves are step_arrays' info
        record, terms = _plain(info["record"]), _plain(info["reward_terms"])
        infos = {a: {"record": record, "reward_terms": terms, "S_dl": info["S_dl"],
                     "per": float(info["per"][i]), "position_error": float(info["position_error"][i])}
                 for i, a in enumerate(agents)}
        return observations, reward_d, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """xi: the concatenation of the M agents' observations (Section VI-B), float32 (M*O,)."""
        if self._obs is None:
            raise RuntimeError("state(): call reset() first")
        return self._obs.reshape(-1).copy()

    def render(self) -> None:
        """No rendering (``render_modes`` is empty); trajectories go through the step records."""
        return None

    def close(self) -> None:
        return None

    # ------------------------------------------------------------------------------------------
    # array API (trainers)
    # ------------------------------------------------------------------------------------------
    def reset_arrays(self, seed: int | None = None, options: dict | None = None) -> np.ndarray:
        """Start an episode; returns the observations (M, O) float32.

        ``seed`` rebuilds the env's seed sequence (None: the next episode of the current one).
        ``options`` may fix ``ue_positions`` (K,2) inside the area, ``uav_positions`` (M,3) inside Q
        and ``uav_velocities`` (M,3); anything not given is drawn. Other keys are ignored with a warning.
        """
        q0 = self._start_episode(seed, options)
        stats = channel_statistics(q0, self.ue_positions, self.config.radio, self.realizations, self._radio_rng,
                                   area=tuple(self.config.area_size))
        return self._first_observation(stats)

    def step_arrays(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, dict]:
        """One slot for all agents: ``actions`` (M, 3+K) -> (obs (M,O) float32, rewards (M,), done, info),
        :meth:`step_record` scored with the env's ``reward``; ``info`` is :func:`step_info`'s."""
        obs, record, done = self.step_record(actions)
        rewards, breakdown = score_step(self.reward, record)
        return obs, rewards, done, step_info(record, breakdown)

    def step_record(self, actions: np.ndarray) -> tuple[np.ndarray, StepRecord, bool]:
        """One slot of physics and radio: ``actions`` (M, 3+K) -> (obs (M,O) float32, the slot's step
        record, done). No reward is evaluated; the caller scores the record."""
        q_tgt = self._start_slot(actions)
        cfg = self.config
        if self.motion == "fm":
            state, _ = execute_fm(self._state, q_tgt, cfg.flight, rng=self._flight_rng, bounds=(self._low, self._high))
        else:
            state = execute_im(self._state, q_tgt, cfg.flight, bounds=(self._low, self._high))
        stats = channel_statistics(state.position, self.ue_positions, cfg.radio, self.realizations, self._radio_rng,
                                   area=tuple(cfg.area_size))
        return self._finish_slot(state, stats)

    # ------------------------------------------------------------------------------------------
    # the phases of reset and step around the flight and the radio, shared with UavCellFreeVecEnv
    # (which runs those two for all its sub-environments in one call each)
    # ------------------------------------------------------------------------------------------
    def _start_episode(self, seed: int | None, options: dict | None) -> np.ndarray:
        """Reset up to the radio: the random streams, the UEs and the initial state; returns q0 (M,3)."""
        fixed = parse_reset_options(options, self.config)
        if seed is not None:
            if not is_integer(seed, 0):
                raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
            self._seed_seq = np.random.SeedSequence(int(seed))
        elif self._seed_seq is None:
            self._seed_seq = np.random.SeedSequence()
        episode = self._seed_seq.spawn(1)[0]
        self.episode_seed = int(episode.generate_state(1)[0])
        ue_seq, init_seq, flight_seq, radio_seq = episode.spawn(4)
        self._flight_rng = np.random.default_rng(flight_seq)
        self._radio_rng = np.random.default_rng(radio_seq)
        ue_rng = np.random.default_rng(ue_seq)
        init_rng = np.random.default_rng(init_seq)

        m, k = self.config.n_uavs, self.config.n_ues
        ue_xy = fixed.get("ue_positions")
        if ue_xy is None:
            ue_xy = self._fixed_layout if self._fixed_layout is not None \
                else ue_rng.uniform(0.0, self.config.area_size, size=(k, 2))
        self.ue_positions = np.column_stack([ue_xy, np.full(k, self._ue_z)])
        self.ue_positions.setflags(write=False)

        self._state = initial_state(self.config, init_rng, fixed.get("uav_positions"), fixed.get("uav_velocities"))

        # Observation at reset: channel statistics at the initial positions, uniform power.
        self._rho = np.full((m, k), 1.0 / k)
        return self._state.position

    def _first_observation(self, stats: Any) -> np.ndarray:
        """Reset after the radio: the observations (M,O) at the initial positions, a fresh episode's counters."""
        terms = downlink_terms(stats, self._rho)
        self._beta = np.array(stats.beta, dtype=np.float64)
        self._beta.setflags(write=False)
        self._obs = self._observe(stats.beta, terms.total_interference, terms.se)
        self._t = 0
        self._steps = []
        self._se_history = []
        self._per_sum = 0.0
        self._per_count = 0
        self.agents = list(self.possible_agents)
        return self._obs.copy()

    def _start_slot(self, actions: np.ndarray) -> np.ndarray:
        """A slot up to the flight: the checked actions mapped; returns the targets q_tgt (M,3)."""
        if self._obs is None:
            raise RuntimeError("step_arrays(): call reset_arrays() / reset() first")
        if self._t >= self.config.episode_length:
            raise RuntimeError(f"step_arrays(): the episode ended after {self.config.episode_length} slots; "
                               "call reset() first")
        a = self._check_actions(actions)
        cfg = self.config
        q_start = self._state.position.copy()
        v_start = self._state.velocity.copy()
        q_tgt = map_position(a[:, :3], q_start, cfg)
        self._slot = (q_start, v_start, q_tgt, map_power(a[:, 3:], cfg, self._ue_order))
        return q_tgt

    def _finish_slot(self, state: QuadState, stats: Any) -> tuple[np.ndarray, StepRecord, bool]:
        """A slot after the flight (``state``) and the radio (``stats`` at its positions): record,
        observations and bookkeeping; returns what :meth:`step_record` does."""
        cfg = self.config
        q_start, v_start, q_tgt, rho = self._slot
        self._state = state
        terms = downlink_terms(stats, rho)
        record = slot_record(cfg, self._t, state, q_start, v_start, q_tgt, rho, self.ue_positions, stats, terms)
        self._rho = rho
        self._beta = record.beta
        self._obs = self._observe(stats.beta, terms.total_interference, terms.se)
        self._t += 1
        self._se_history.append(record.se_mean)
        self._per_sum += float(record.per.sum())
        self._per_count += self.n_agents
        if self.keep_records:
            self._steps.append(record)
        done = self._t >= cfg.episode_length
        if done:
            self.agents = []
        return self._obs.copy(), record, done

    # ------------------------------------------------------------------------------------------
    # episode metrics and records
    # ------------------------------------------------------------------------------------------
    def episode_metrics(self) -> dict[str, float]:
        """``S_ep``: mean SE over the last ``se_window`` slots run so far; ``PER_ep``: mean PER over
        all UAVs and slots so far. Final values after the last slot; running values before."""
        if not self._se_history:
            raise RuntimeError("episode_metrics(): no slot has been run since reset()")
        window = self._se_history[-self.config.se_window:]
        return {"S_ep": float(np.mean(window)), "PER_ep": self._per_sum / self._per_count}

    def episode_record(self, meta: dict | None = None) -> EpisodeRecord:
        """The current episode's step records stacked (needs ``keep_records=True`` and >= 1 slot)."""
        if not self.keep_records:
            raise RuntimeError("episode_record(): construct the env with keep_records=True")
        if not self._steps:
            raise RuntimeError("episode_record(): no slot has been run since reset()")
        info = {"motion": self.motion, "episode_seed": self.episode_seed, **self.episode_metrics()}
        return EpisodeRecord.from_steps(self._steps, meta={**info, **(meta or {})})

    @property
    def t(self) -> int:
        """slots run in the current episode"""
        return self._t

    @property
    def uav_positions(self) -> np.ndarray:
        """(M,3) current realized UAV positions [m] (copy)"""
        return self._state.position.copy()

    @property
    def flight_state(self) -> QuadState:
        """the current ``lere.flight.QuadState`` of all UAVs (read-only arrays)"""
        return self._state

    @property
    def beta(self) -> np.ndarray:
        """(M,K) large-scale fading gains at the current realized positions (read-only)"""
        return self._beta

    @property
    def ue_order(self) -> np.ndarray:
        """(M,K) the UE order of the current observations and of the next power action: entry j of
        agent m's power action is for UE ``ue_order[m, j]`` (``lere.env.observation.ue_order``; read-only)"""
        return self._ue_order

    @property
    def last_rho(self) -> np.ndarray:
        """(M,K) power allocation of the last slot (uniform 1/K after reset)"""
        return self._rho.copy()

    # ------------------------------------------------------------------------------------------
    # internals
    # ------------------------------------------------------------------------------------------
    def _observe(self, beta: np.ndarray, total_interference: np.ndarray, se: np.ndarray) -> np.ndarray:
        self._ue_order = ue_order(beta, self.config)
        self._ue_order.setflags(write=False)
        return build_observations(self.config, self._state.x, self._rho, self.ue_positions, beta,
                                  total_interference, se, self.config.radio.noise_power, self._ue_order)

    def _check_agent_action(self, agent: str, action: Any) -> np.ndarray:
        return check_agent_action(agent, action, self.action_dim)

    def _check_actions(self, actions: Any) -> np.ndarray:
        return check_actions(actions, self.possible_agents, self.action_dim)
