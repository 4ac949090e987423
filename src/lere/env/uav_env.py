"""The multi-UAV cell-free massive MIMO deployment task as a PettingZoo ``ParallelEnv`` (Section VI-A).

One slot: every agent's action is mapped to a target position and a power allocation
(:mod:`lere.env.actions`), the UAVs execute their targets (FM: Algorithm 1 over T_f; IM: hovering at
the target), the channel statistics and the UatF downlink terms are computed at the realized
positions, the step record (:class:`lere.record.StepRecord`) is filled and the next observations
(:mod:`lere.env.observation`) are built: that is :meth:`UavCellFreeEnv.step_record`, physics and radio
only. The reward, a pure function of the step record, is applied on top of it: by the PettingZoo face
(``step`` / ``step_arrays`` score the record with the env's ``reward``) or by the caller
(:mod:`lere.marl.rollout` scores with the reward it is given). Episodes end by truncation after T slots.

Randomness: one ``numpy.random.SeedSequence`` per env, rebuilt from the seed in ``reset``; each
episode spawns a child that spawns four independent streams (UEs, initial UAV state, flight
disturbances, radio Monte Carlo), so IM and FM runs with the same seed see the same UEs, the same
initial states and common radio random numbers. ``reset(seed=None)`` continues with the next
episode of the current sequence (a fresh OS-entropy sequence on the very first reset).

Initial state (docs/design.md "Environment"): positions uniform in Q, redrawn by rejection until all
pairs are at least d_min apart; horizontal velocity in a uniform random direction with speed
U(0, max_initial_speed) (a horizontal transit: vertical speeds above the climb/descent caps would
be unphysical); level attitude with uniform random yaw, zero body rates; rotors at hover speed.
UEs uniform in the area at ``radio.ue_height``, fixed within an episode. With
``ScenarioConfig.ue_layout = "fixed"`` every episode uses the one layout :func:`fixed_ue_layout` draws
from ``layout_seed`` (the paper's reading: one user configuration, episodes differ in the initial UAV
states and the radio draws); the other streams are the same as with ``"episode"``.

Action layout: ``[a_q (3), a_rho (K)]`` per agent; entry j of agent m's ``a_rho`` is for UE
``env.ue_order[m, j]`` (strongest channel first by default, the order of the observation's per-UE
blocks; see :mod:`lere.env.observation`).

Action handling: actions are clipped to [-1, 1] (out-of-range values are a policy's business, e.g.
exploration noise); NaN/inf entries, wrong shapes and (dict API) missing or unknown agent keys raise
``ValueError`` naming the agent.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from lere.config import ScenarioConfig, is_integer
from lere.env.actions import check_actions, check_agent_action, map_position, map_power
from lere.env.observation import boundary_distances, build_observations, observation_dim, ue_order
from lere.env.reset_options import parse_reset_options
from lere.flight import QuadState, execute_fm, execute_im
from lere.radio import channel_statistics, downlink_terms
from lere.record import EpisodeRecord, StepRecord
from lere.rewards import get_reward, score_step

__all__ = ["UavCellFreeEnv", "MOTIONS", "fixed_ue_layout", "step_info"]

MOTIONS = ("fm", "im")
"""execution models: finite-horizon flight (FM, Algorithm 1) or ideal motion (IM, q_act = q_tgt)"""

_PLACEMENT_TRIES = 10_000
_TINY = 1e-9
_LAYOUT_STREAM = 0x1A70  # keeps the fixed layout's stream apart from any episode seed's


def step_info(record: StepRecord, breakdown: Any) -> dict[str, Any]:
    """The ``info`` of ``step_arrays``: the ``record``, its ``reward_terms`` (the reward's breakdown),
    ``S_dl`` (the slot's mean SE), ``per`` and ``position_error`` (M,)."""
    return {"record": record, "reward_terms": breakdown, "S_dl": record.se_mean, "per": record.per,
            "position_error": record.position_error}


def fixed_ue_layout(config: ScenarioConfig) -> np.ndarray:
    """The UE positions (K,2) of ``ue_layout = "fixed"``: uniform in the area, drawn from ``layout_seed`` alone."""
    rng = np.random.default_rng(np.random.SeedSequence([config.layout_seed, _LAYOUT_STREAM]))
    return rng.uniform(0.0, config.area_size, size=(config.n_ues, 2))


class UavCellFreeEnv(ParallelEnv):
    """M UAV access points serving K ground UEs; agents ``uav_0..uav_{M-1}``, T slots per episode.

    Parameters
    ----------
    config: the scenario (``ScenarioConfig()`` when None).
    motion: ``"fm"`` (flight execution over T_f) or ``"im"`` (ideal motion).
    reward: an object with ``evaluate(record: StepRecord) -> RewardBreakdown`` (``.total`` (M,)) that
        ``step`` / ``step_arrays`` score each slot with; None uses ``lere.rewards.get_reward("lere_opt")``.
        :meth:`step_record` does not use it.
    realizations: Monte Carlo channel realizations per slot (``config.radio.realizations`` when None;
        evaluation passes ``config.radio.eval_realizations``).
    keep_records: keep every step record of the current episode for :meth:`episode_record`.
    """

    metadata = {"name": "uav_cellfree_v0", "render_modes": [], "is_parallelizable": True}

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
        infos = {a: {"record": info["record"], "reward_terms": info["reward_terms"], "S_dl": info["S_dl"],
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

        q0 = fixed["uav_positions"] if "uav_positions" in fixed else self._draw_positions(init_rng)
        speed = init_rng.uniform(0.0, self.config.max_initial_speed, size=m)
        heading = init_rng.uniform(-np.pi, np.pi, size=m)
        yaw = init_rng.uniform(-np.pi, np.pi, size=m)
        v0 = fixed.get("uav_velocities")
        if v0 is None:
            v0 = np.column_stack([speed * np.cos(heading), speed * np.sin(heading), np.zeros(m)])
        x = np.zeros((m, 12))
        x[:, 0:3] = q0
        x[:, 3:6] = v0
        x[:, 8] = yaw
        self._state = QuadState(x, np.full((m, 4), self.config.flight.hover_rotor_speed))

        # Observation at reset: channel statistics at the initial positions, uniform power.
        self._rho = np.full((m, k), 1.0 / k)
        return q0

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
        record = self._record(q_start, v_start, q_tgt, rho, stats, terms)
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

    def _record(self, q_start: np.ndarray, v_start: np.ndarray, q_tgt: np.ndarray, rho: np.ndarray,
                stats: Any, terms: Any) -> StepRecord:
        cfg = self.config
        q_act = self._state.position
        v = self._state.velocity
        error = np.linalg.norm(q_act - q_tgt, axis=1)
        move = q_tgt - q_start
        displacement = np.linalg.norm(move, axis=1)
        start_speed = np.linalg.norm(v_start, axis=1)
        # cos of the angle between the initial velocity and the commanded direction; 1 when either is ~0.
        both = (start_speed > _TINY) & (displacement > _TINY)
        dot = np.einsum("ij,ij->i", v_start, move)
        cos_theta = np.where(both, dot / np.where(both, start_speed * displacement, 1.0), 1.0)
        diff = q_act[:, None, :] - q_act[None, :, :]
        pair = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
        np.fill_diagonal(pair, np.inf)
        return StepRecord(
            t=self._t, n_slots=cfg.episode_length, q_start=q_start, v_start=v_start, q_tgt=q_tgt, q_act=q_act,
            v=v, attitude=self._state.attitude, omega=self._state.omega, position_error=error,
            displacement=displacement, per=error / np.maximum(displacement, cfg.per_min_displacement),
            speed=np.linalg.norm(v, axis=1), start_speed=start_speed, cos_theta_v=np.clip(cos_theta, -1.0, 1.0),
            ue_pos=self.ue_positions, distance=stats.distance, beta=stats.beta, kappa=stats.kappa,
            p_los=stats.p_los, se=terms.se, sinr=terms.sinr, signal=terms.signal, interference=terms.interference,
            total_interference=terms.total_interference, noise_power=cfg.radio.noise_power, rho=rho,
            p_dl=rho * cfg.radio.max_power, tx_power=terms.tx_power,
            boundary_distance=boundary_distances(q_act, self._low, self._high), pair_distance=pair,
            region_low=self._low, region_high=self._high, d_min=cfg.min_separation,
            max_speed=cfg.flight.max_speed_xy, se_mean=float(np.mean(terms.se)))

    def _draw_positions(self, rng: np.random.Generator) -> np.ndarray:
        """Uniform positions in Q, redrawn until every pair is at least d_min apart."""
        m = self.config.n_uavs
        d_min = self.config.min_separation
        for _ in range(_PLACEMENT_TRIES):
            q0 = rng.uniform(self._low, self._high, size=(m, 3))
            diff = q0[:, None, :] - q0[None, :, :]
            dist = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff)) + np.diag(np.full(m, np.inf))
            if dist.min() >= d_min:
                return q0
        raise ValueError(f"could not place {m} UAVs in Q at least min_separation = {d_min} m apart in "
                         f"{_PLACEMENT_TRIES} draws; enlarge Q or lower min_separation")

    def _check_agent_action(self, agent: str, action: Any) -> np.ndarray:
        return check_agent_action(agent, action, self.action_dim)

    def _check_actions(self, actions: Any) -> np.ndarray:
        return check_actions(actions, self.possible_agents, self.action_dim)
