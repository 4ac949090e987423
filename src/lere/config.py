"""Every parameter of the system in frozen, validated dataclasses, with TOML load/save.

Values come from the paper's Table "Default Simulation Parameters"; where the paper is silent the
defaults are the choices recorded in docs/design.md. Each field carries its unit, paper symbol and
allowed range in its metadata; ``__post_init__`` checks type, finiteness and range and names the
field in the error. A TOML file has the sections ``[scenario]``, ``[scenario.flight]``,
``[scenario.radio]``, ``[maddpg]`` and ``[evolution]``; unknown keys are rejected.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from lere.io import atomic_write_text

__all__ = [
    "ConfigError",
    "FlightParams",
    "FLIGHT_PROFILES",
    "with_flight_profile",
    "apply_flight_profile",
    "RadioParams",
    "ScenarioConfig",
    "MaddpgConfig",
    "PAPER_MADDPG",
    "EvolutionConfig",
    "LereConfig",
    "apply_ue_layout",
    "load_config",
    "save_config",
    "config_from_dict",
    "config_to_dict",
]


class ConfigError(ValueError):
    """A parameter is missing, of the wrong type, non-finite or outside its allowed range."""


def param(default: Any, doc: str, lo: float | None = None, hi: float | None = None,
          *, lo_open: bool = False, hi_open: bool = False, choices: tuple[str, ...] | None = None,
          length: int | None = None) -> Any:
    """A dataclass field with its documentation and the range ``__post_init__`` enforces."""
    return field(default=default, metadata={
        "doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open,
        "choices": choices, "length": length})


def _range_text(meta: dict) -> str:
    lo, hi = meta["lo"], meta["hi"]
    # an unbounded side is open: infinities are never allowed (every value must be finite)
    left = "(" if meta["lo_open"] or lo is None else "["
    right = ")" if meta["hi_open"] or hi is None else "]"
    return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"


def _check_scalar(owner: str, name: str, value: Any, kind: type, meta: dict) -> None:
    where = f"{owner}.{name}"
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be a bool, got {value!r}")
        return
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {value!r}")
        if meta["choices"] is not None and value not in meta["choices"]:
            raise ConfigError(f"{where} = {value!r} is not one of {list(meta['choices'])}")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where} must be a number, got {value!r}")
    if kind is int and not isinstance(value, int):
        raise ConfigError(f"{where} must be an integer, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{where} = {value!r} must be finite; allowed range {_range_text(meta)}")
    lo, hi = meta["lo"], meta["hi"]
    bad_lo = lo is not None and (value <= lo if meta["lo_open"] else value < lo)
    bad_hi = hi is not None and (value >= hi if meta["hi_open"] else value > hi)
    if bad_lo or bad_hi:
        raise ConfigError(f"{where} = {value!r} is outside the allowed range {_range_text(meta)}")


def _hints(cls: type) -> dict[str, Any]:
    """Field types of a parameter dataclass, ``X | None`` read as ``X`` (None only ever means "take the
    profile's value", resolved in ``__post_init__`` before validation)."""
    out = {}
    for name, kind in typing.get_type_hints(cls).items():
        args = typing.get_args(kind)
        if isinstance(kind, types.UnionType) and type(None) in args:
            kind = next(a for a in args if a is not type(None))
        out[name] = kind
    return out


def _validate(obj: Any) -> None:
    """Check every field of a parameter dataclass against its type and metadata."""
    owner = type(obj).__name__
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        kind = hints[f.name]
        if dataclasses.is_dataclass(kind):
            if not isinstance(value, kind):
                raise ConfigError(f"{owner}.{f.name} must be a {kind.__name__}, got {type(value).__name__}")
            continue
        meta = f.metadata
        if typing.get_origin(kind) is tuple:
            elem = typing.get_args(kind)[0]
            if not isinstance(value, tuple):
                raise ConfigError(f"{owner}.{f.name} must be a tuple, got {value!r}")
            if meta.get("length") is not None and len(value) != meta["length"]:
                raise ConfigError(f"{owner}.{f.name} must have {meta['length']} entries, got {len(value)}")
            for i, v in enumerate(value):
                _check_scalar(owner, f"{f.name}[{i}]", v, elem, meta)
        else:
            _check_scalar(owner, f.name, value, kind, meta)


# ----------------------------------------------------------------------------------------------
# Flight (Sections III, IV; Table "Default Simulation Parameters"; docs/design.md "Flight")
# ----------------------------------------------------------------------------------------------
FLIGHT_PROFILES: dict[str, dict[str, Any]] = {
    # The paper's table read literally: K_le = 1 1/s makes the roll/pitch loop slower than the horizontal
    # velocity loop it serves (K_vel g ~ 2.16 1/s), so translation is under-damped (zeta ~ 0.18).
    "paper": {"k_le": (1.0, 1.0, 0.91), "rate_limit": False, "tilt_limit": "axis"},
    # PX4's multicopter defaults (MC_ROLL_P = MC_PITCH_P = 6.5, MC_YAW_P = 2.8; body-rate setpoints
    # limited, tilt limited on its norm): attitude several times faster than translation.
    "px4": {"k_le": (6.5, 6.5, 2.8), "rate_limit": True, "tilt_limit": "norm"},
}
"""Controller profile -> the values it gives the profile-governed FlightParams fields left unset."""


@dataclass(frozen=True)
class FlightParams:
    """Quadrotor airframe, motors, cascaded controller and FM execution horizon.

    Airframe: the 1.5 kg F450-class model used by public quadrotor simulators with this parameter
    family; controller gains and rotor coefficients from the paper's table.

    ``profile`` fills the fields of :data:`FLIGHT_PROFILES` (``k_le``, ``rate_limit``, ``tilt_limit``)
    that are not given explicitly; an explicit value wins. After construction every field holds its
    resolved value, so ``dataclasses.replace(p, profile=...)`` keeps the old profile's values: switch
    profiles with :func:`with_flight_profile`.
    """

    profile: str = param("paper", "controller profile: 'paper' (the table's literal gains) or 'px4' (PX4-like "
                         "attitude loop); sets k_le, rate_limit and tilt_limit unless given",
                         choices=tuple(FLIGHT_PROFILES))

    mass: float = param(1.5, "m_q: vehicle mass [kg] (docs/design.md)", 0.0, None, lo_open=True)
    gravity: float = param(9.8, "g: gravitational acceleration [m/s^2]", 0.0, None, lo_open=True)
    arm_length: float = param(0.225, "L: rotor arm length [m] (docs/design.md)", 0.0, None, lo_open=True)
    inertia: tuple[float, ...] = param((1.75e-2, 1.75e-2, 3.18e-2), "J: diagonal inertia [kg m^2]",
                                       0.0, None, lo_open=True, length=3)
    rotor_inertia: float = param(9.90e-5, "J_in: rotor inertia [kg m^2]", 0.0, None)
    thrust_coeff: float = param(1.25e-5, "C_T: rotor thrust coefficient [N s^2/rad^2]", 0.0, None, lo_open=True)
    torque_coeff: float = param(1.63e-7, "C_M: reaction-torque coefficient [N m s^2/rad^2]", 0.0, None, lo_open=True)
    throttle_gain: float = param(685.0, "C_varpi: throttle-to-speed gain [rad/s]", 0.0, None, lo_open=True)
    speed_bias: float = param(166.0, "varpi_b: rotor-speed bias [rad/s]", 0.0, None)
    motor_time_constant: float = param(0.0136, "T_m: motor time constant [s] (docs/design.md)", 0.0, None, lo_open=True)
    k_pos: tuple[float, ...] = param((0.42, 0.42, 0.65), "K_pos: position-loop gains [1/s]", 0.0, None, length=3)
    k_vel_xy: tuple[float, ...] = param((0.22, 0.22), "K_vel,xy: horizontal velocity-loop gains [rad s/m]",
                                        0.0, None, length=2)
    k_vel_z: float = param(0.33, "K_vel,z: vertical velocity-loop gain [throttle s/m]", 0.0, None)
    k_le: tuple[float, ...] | None = param(None, "K_le: attitude-loop gains [1/s] (profile: paper (1, 1, 0.91), "
                                           "px4 (6.5, 6.5, 2.8))", 0.0, None, length=3)
    rate_limit: bool | None = param(None, "clip the body-rate command K_le e_att to +-max_body_rate_deg "
                                    "(profile: paper False, px4 True)")
    max_body_rate_deg: tuple[float, ...] = param((220.0, 220.0, 200.0), "body-rate command limits (roll, pitch, "
                                                 "yaw) when rate_limit [deg/s] (PX4's MC_*RATE_MAX)",
                                                 0.0, None, lo_open=True, length=3)
    tilt_limit: str | None = param(None, "how max_tilt_deg caps the roll/pitch references: 'axis' (each one "
                                   "clipped) or 'norm' (the pair scaled to norm <= cap) (profile: paper axis, "
                                   "px4 norm)", choices=("axis", "norm"))
    k_lar: tuple[float, ...] = param((0.25, 0.25, 0.25), "K_lar: angular-rate-loop gains [throttle s/rad]",
                                     0.0, None, length=3)
    max_speed_xy: float = param(12.0, "horizontal speed-command cap (norm) [m/s] (docs/design.md, PX4-like)",
                                0.0, None, lo_open=True)
    max_climb: float = param(3.0, "climb-rate command cap [m/s] (docs/design.md)", 0.0, None, lo_open=True)
    max_descent: float = param(2.0, "descent-rate command cap [m/s] (docs/design.md)", 0.0, None, lo_open=True)
    max_tilt_deg: float = param(35.0, "roll/pitch reference cap, per axis or on the norm (tilt_limit) [deg] "
                                "(docs/design.md)", 0.0, 89.0, lo_open=True)
    n_steps: int = param(1200, "N_f: flight-control iterations per slot", 1, None)
    step_size: float = param(0.005, "h: flight-control / RK4 step [s]", 0.0, 0.1, lo_open=True)
    disturbance: bool = param(True, "draw the disturbances d_v, d_omega (False: exactly zero)")
    disturbance_std_v: float = param(0.1, "std of d_v, constant within a slot [m/s^2] (docs/design.md)", 0.0, None)
    disturbance_std_omega: float = param(1e-4, "std of d_omega, constant within a slot [N m] (docs/design.md)",
                                         0.0, None)

    def __post_init__(self) -> None:
        # A bad profile leaves its fields None; _validate then names the profile (checked first).
        for name, value in FLIGHT_PROFILES.get(self.profile, {}).items() if isinstance(self.profile, str) else ():
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)
        _validate(self)
        if self.hover_throttle >= 1.0:
            raise ConfigError(f"FlightParams: hover throttle {self.hover_throttle:.3f} >= 1, the vehicle cannot "
                              "hover; lower mass or raise thrust_coeff / throttle_gain")

    @property
    def hover_rotor_speed(self) -> float:
        """Rotor speed at which four rotors carry the weight [rad/s]."""
        return math.sqrt(self.mass * self.gravity / (4.0 * self.thrust_coeff))

    @property
    def hover_throttle(self) -> float:
        """u_ff: gravity-compensation feed-forward throttle (about 0.549 by default)."""
        return (self.hover_rotor_speed - self.speed_bias) / self.throttle_gain

    @property
    def horizon(self) -> float:
        """T_f = N_f h: finite execution horizon of one slot [s]."""
        return self.n_steps * self.step_size


def with_flight_profile(params: FlightParams, profile: str) -> FlightParams:
    """``params`` under ``profile``: each profile-governed field still at its current profile's value
    takes the new profile's; a field set to something else (by the user) is kept."""
    if profile not in FLIGHT_PROFILES:
        raise ConfigError(f"flight profile {profile!r} is not one of {list(FLIGHT_PROFILES)}")
    old = FLIGHT_PROFILES[params.profile]
    changes = {name: value for name, value in FLIGHT_PROFILES[profile].items()
               if getattr(params, name) == old[name]}
    return dataclasses.replace(params, profile=profile, **changes)


def apply_flight_profile(config: LereConfig, profile: str | None) -> LereConfig:
    """``config`` with its scenario's flight parameters under ``profile`` (None: unchanged)."""
    if profile is None:
        return config
    scenario = dataclasses.replace(config.scenario, flight=with_flight_profile(config.scenario.flight, profile))
    return dataclasses.replace(config, scenario=scenario)


def apply_ue_layout(config: LereConfig, ue_layout: str | None, layout_seed: int | None = None) -> LereConfig:
    """``config`` with its scenario's user layout (``"episode"`` or ``"fixed"``) and layout seed; None keeps each."""
    changes: dict[str, Any] = {}
    if ue_layout is not None:
        changes["ue_layout"] = ue_layout
    if layout_seed is not None:
        changes["layout_seed"] = layout_seed
    return dataclasses.replace(config, scenario=dataclasses.replace(config.scenario, **changes)) if changes else config


# ----------------------------------------------------------------------------------------------
# Radio (Section II; Table; docs/design.md "Radio")
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RadioParams:
    """A2G channel, pilots, precoding and the Monte Carlo UatF evaluation."""

    n_antennas: int = param(6, "N: antennas per UAV ULA", 1, 256)
    max_power: float = param(0.4, "p_m: DL power budget per UAV [W]", 0.0, None, lo_open=True)
    ul_power: float = param(0.2, "p_k^ul: UL pilot power per UE [W]", 0.0, None, lo_open=True)
    carrier_frequency: float = param(2e9, "f_c: carrier frequency [Hz]", 0.0, None, lo_open=True)
    speed_of_light: float = param(3e8, "c_0: speed of light [m/s]", 0.0, None, lo_open=True)
    antenna_spacing: float = param(0.5, "d_a / lambda: element spacing in wavelengths", 0.0, None, lo_open=True)
    coherence_block: int = param(200, "tau_c: channel uses per coherence block", 2, None)
    n_pilots: int = param(2, "tau_p: orthogonal pilots (1 <= tau_p <= K)", 1, None)
    los_a: float = param(9.61, "vartheta: LoS-probability environment parameter", 0.0, None, lo_open=True)
    los_b: float = param(0.16, "zeta: LoS-probability environment parameter", 0.0, None, lo_open=True)
    excess_loss_los_db: float = param(1.0, "eta_LoS: LoS excess loss [dB]", 0.0, None)
    excess_loss_nlos_db: float = param(20.0, "eta_NLoS: NLoS excess loss [dB]", 0.0, None)
    bandwidth: float = param(20e6, "system bandwidth [Hz] (docs/design.md)", 0.0, None, lo_open=True)
    noise_figure_db: float = param(7.0, "receiver noise figure [dB] (docs/design.md)", 0.0, None)
    asd_deg: float = param(10.0, "angular standard deviation of local scattering [deg] (docs/design.md)", 0.0, 90.0)
    ue_height: float = param(1.5, "UE antenna height [m]", 0.0, None)
    realizations: int = param(200, "Monte Carlo channel realizations per slot in training", 1, None)
    eval_realizations: int = param(1000, "Monte Carlo channel realizations per slot in evaluation", 1, None)

    def __post_init__(self) -> None:
        _validate(self)
        if self.n_pilots >= self.coherence_block:
            raise ConfigError(f"RadioParams.n_pilots = {self.n_pilots} must be below coherence_block = "
                              f"{self.coherence_block}")

    @property
    def wavelength(self) -> float:
        """lambda = c_0 / f_c [m] (0.15 m by default, as in the table)."""
        return self.speed_of_light / self.carrier_frequency

    @property
    def noise_power(self) -> float:
        """sigma^2 = -174 dBm/Hz + 10 log10(B) + NF, in watts (about 3.98e-13 W)."""
        dbm = -174.0 + 10.0 * math.log10(self.bandwidth) + self.noise_figure_db
        return 10.0 ** ((dbm - 30.0) / 10.0)

    @property
    def prelog(self) -> float:
        """(tau_c - tau_p) / tau_c: fraction of the block used for DL data."""
        return (self.coherence_block - self.n_pilots) / self.coherence_block


# ----------------------------------------------------------------------------------------------
# Scenario (Sections II, V, VIII-A; docs/design.md "Environment")
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ScenarioConfig:
    """The multi-UAV deployment task: region, agents, episode and the action mapping."""

    n_uavs: int = param(4, "M: UAV access points (agents)", 1, 64)
    n_ues: int = param(10, "K: ground UEs", 1, 512)
    area_size: tuple[float, ...] = param((1000.0, 1000.0), "A = [0, ax] x [0, ay]: service area [m]",
                                         0.0, None, lo_open=True, length=2)
    altitude_range: tuple[float, ...] = param((50.0, 200.0), "Q altitude bounds [z_min, z_max] [m]",
                                              0.0, None, lo_open=True, length=2)
    episode_length: int = param(100, "T: slots per episode", 1, None)
    max_displacement: tuple[float, ...] = param((50.0, 50.0, 15.0), "dq_max: displacement per slot at |a|=1 [m]",
                                                0.0, None, lo_open=True, length=3)
    min_separation: float = param(20.0, "d_min: minimum UAV separation [m]", 0.0, None)
    se_window: int = param(5, "slots at the end of an episode averaged into S_ep", 1, None)
    max_initial_speed: float = param(5.0, "initial UAV speed ~ U(0, this) [m/s]", 0.0, None)
    power_action_gain: float = param(5.0, "c in rho_mk = sigmoid(c a_k) / max(1, sum_k sigmoid(c a_k)); with "
                                     "a in [-1, 1] it sets the reachable power ratio between UEs (e^c)",
                                     0.0, None, lo_open=True)
    ue_order: str = param("gain", "order of the UEs in each agent's per-UE observation blocks and power action: "
                          "'gain' (strongest beta_mk first, layout-invariant) or 'index'", choices=("gain", "index"))
    ue_layout: str = param("episode", "user layout: 'episode' (a new uniform layout every episode: a policy must "
                           "generalise over layouts) or 'fixed' (one layout drawn from layout_seed, kept for "
                           "training and testing; episodes vary the initial UAV states and the radio draws)",
                           choices=("episode", "fixed"))
    layout_seed: int = param(0, "seed of the one user layout when ue_layout = 'fixed'", 0, None)
    per_min_displacement: float = param(1.0, "PER denominator floor for tiny commanded moves [m]",
                                        0.0, None, lo_open=True)
    flight: FlightParams = field(default_factory=FlightParams)
    radio: RadioParams = field(default_factory=RadioParams)

    def __post_init__(self) -> None:
        _validate(self)
        zmin, zmax = self.altitude_range
        if zmin >= zmax:
            raise ConfigError(f"ScenarioConfig.altitude_range = {self.altitude_range} must be increasing")
        if zmin <= self.radio.ue_height:
            raise ConfigError(f"ScenarioConfig.altitude_range[0] = {zmin} must exceed the UE height "
                              f"{self.radio.ue_height}")
        if self.se_window > self.episode_length:
            raise ConfigError(f"ScenarioConfig.se_window = {self.se_window} exceeds episode_length = "
                              f"{self.episode_length}")
        if self.radio.n_pilots > self.n_ues:
            raise ConfigError(f"RadioParams.n_pilots = {self.radio.n_pilots} must be <= n_ues = {self.n_ues}")

    @property
    def region_low(self) -> tuple[float, float, float]:
        """Lower corner of the deployment region Q [m]."""
        return (0.0, 0.0, self.altitude_range[0])

    @property
    def region_high(self) -> tuple[float, float, float]:
        """Upper corner of the deployment region Q [m]."""
        return (self.area_size[0], self.area_size[1], self.altitude_range[1])


# ----------------------------------------------------------------------------------------------
# MADDPG (Section VI-B; Table)
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MaddpgConfig:
    """MADDPG hyper-parameters.

    ``learner`` picks the architecture. ``"shared"`` (the default, the one that learns the deployment
    within a 30-minute budget; docs/design.md "Learner") shares one actor and one agent-centred twin
    critic across the UAVs, adds TD3's clipped double-Q target, target-policy smoothing and delayed
    actor updates, and writes each action as a learned residual on a decentralized prior (the Lloyd
    step toward the agent's own Voronoi cell and PPA power, both computed from the agent's own
    observation) held by a non-vanishing anchor. ``"paper"`` is Section VI-B literally: one actor and
    one critic per UAV on the global observation. :meth:`paper` gives the paper's learner with the
    paper's Table values. Fields marked "(shared)" are read by the shared learner only.
    """

    learner: str = param("shared", "architecture: 'shared' (shared actor / agent-centred twin critic, residual "
                         "heads on the Lloyd-PPA prior) or 'paper' (per-UAV actors and critics, Section VI-B)",
                         choices=("shared", "paper"))
    hidden: tuple[int, ...] = param((256, 256), "l_NN: hidden-layer widths of actor and critic", 1, 4096)
    lr_actor: float = param(3e-4, "eta_a: actor learning rate", 0.0, 1.0, lo_open=True)
    lr_critic: float = param(1e-3, "eta_c: critic learning rate", 0.0, 1.0, lo_open=True)
    gamma: float = param(0.95, "gamma: discount factor (paper 0.99; 0.95 lets values propagate within a "
                         "30-minute budget: a UAV reaches its cell in ~10 slots)", 0.0, 1.0)
    reward_scale: float = param(1.0, "factor on the rewards in the TD target (keeps Q ~ r / (1 - gamma) near O(10) "
                                "for the critic; logged rewards and returns stay unscaled)", 0.0, None, lo_open=True)
    tau: float = param(0.005, "tau_s: soft target-update coefficient (paper 0.001; 0.005 is TD3's value)",
                       0.0, 1.0, lo_open=True)
    buffer_size: int = param(100_000, "|D|: replay capacity (joint transitions)", 1, None)
    batch_size: int = param(256, "B_size: minibatch size (paper 128)", 1, None)
    warmup_steps: int = param(2_000, "env steps before the first update (paper learner: uniform-random actions; "
                              "shared learner: the prior policy plus noise)", 0, None)
    update_every: int = param(4, "env steps between update rounds (paper 1; one update per 4 steps spends the "
                              "budget on more episodes)", 1, None)
    updates_per_round: int = param(1, "gradient updates per update round", 1, None)
    noise: str = param("ou", "exploration process: 'gaussian' (independent per step) or 'ou' (Ornstein-Uhlenbeck, "
                       "correlated over slots, so a position offset persists long enough for the flight "
                       "dynamics to act on it)", choices=("gaussian", "ou"))
    ou_theta: float = param(0.15, "OU mean-reversion rate per slot (noise='ou')", 0.0, 1.0, lo_open=True)
    noise_std_start: float = param(0.4, "initial exploration std (action units; the OU stationary std)", 0.0, None)
    noise_std_end: float = param(0.15, "final exploration std, the floor after the decay", 0.0, None)
    noise_decay_episodes: int = param(500, "episodes of linear decay from start to end std", 1, None)
    twin_critics: bool = param(True, "(shared) TD3 clipped double-Q: two critics, the target takes their minimum")
    policy_delay: int = param(2, "(shared) critic updates per actor and target update (TD3)", 1, None)
    target_noise_std: float = param(0.2, "(shared) target-policy smoothing noise std (TD3)", 0.0, None)
    target_noise_clip: float = param(0.5, "(shared) clip of the target-policy smoothing noise", 0.0, None)
    prior: str = param("lloyd-ppa", "(shared) the action prior the actor's output is a residual on, computed "
                       "from the agent's own observation: 'lloyd-ppa' (Lloyd step to my Voronoi cell, PPA power), "
                       "'kmeans-ppa' (to my matched K-means centre, PPA power) or 'none'",
                       choices=("lloyd-ppa", "kmeans-ppa", "none"))
    prior_altitude: float = param(0.25, "(shared) the Lloyd prior's altitude as a fraction of Q's altitude range "
                                  "(0 = z_min, 1 = z_max)", 0.0, 1.0)
    anchor_weight: float = param(0.02, "(shared) weight of the L2 anchor on the actor's residual (pre-tanh) "
                                 "against the Q term normalised by its mean magnitude (TD3+BC); it never "
                                 "decays, so the critic's gradient cannot walk the policy far off the prior "
                                 "(1.0 keeps the policy at the prior, 0.005 lets it drift below it)", 0.0, None)
    grad_clip: float = param(1.0, "gradient-norm clip for actor and critic", 0.0, None, lo_open=True)
    actor_preact_reg: float = param(1e-3, "L2 weight on the actor's pre-tanh output in the actor loss (the "
                                    "original MADDPG code's regulariser; keeps tanh out of saturation)", 0.0, None)
    eval_every: int = param(25, "episodes between periodic evaluations", 1, None)
    eval_episodes: int = param(5, "episodes per periodic evaluation (fixed test seeds)", 1, None)
    checkpoint_every: int = param(10, "episodes between checkpoints", 1, None)
    episodes: int = param(600, "training episodes of a run when the caller gives none (the default learner: "
                          "about 15 min of one core; its test S_ep levels off after ~200)", 1, None)
    eval_seed: int = param(10_000, "first fixed test seed of the periodic evaluations (seeds s, s+1, ...)", 0, None)
    save_buffer: bool = param(True, "keep the replay buffer in checkpoints (a resumed run then equals an "
                              "uninterrupted one; without it the buffer refills from empty)")

    def __post_init__(self) -> None:
        _validate(self)
        if self.noise_std_end > self.noise_std_start:
            raise ConfigError(f"MaddpgConfig.noise_std_end = {self.noise_std_end} exceeds noise_std_start = "
                              f"{self.noise_std_start}; exploration noise decays")

    @classmethod
    def paper(cls, **overrides: Any) -> MaddpgConfig:
        """Section VI-B's MADDPG with the paper's Table values (gamma 0.99, tau 0.001, batch 128, buffer 5e4,
        an update every step) and Gaussian exploration 0.3 -> 0.05 over 200 episodes after 1000 uniform steps."""
        return cls(**{**PAPER_MADDPG, **overrides})


PAPER_MADDPG: dict[str, Any] = {"learner": "paper", "gamma": 0.99, "tau": 0.001, "buffer_size": 50_000,
                                "batch_size": 128, "warmup_steps": 1_000, "update_every": 1, "noise": "gaussian",
                                "noise_std_start": 0.3, "noise_std_end": 0.05, "noise_decay_episodes": 200}
"""The MaddpgConfig fields that differ between the default (shared) learner and the paper's MADDPG:
Section VI-B's architecture with the Table's gamma, tau, buffer and batch, an update every step, and
Gaussian exploration; presets named 'paper' apply these."""


# ----------------------------------------------------------------------------------------------
# Evolution (Section VII, Algorithm 2; VIII-A)
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EvolutionConfig:
    """LERE / EUREKA reward-evolution loop.

    ``iterations`` / ``candidates`` apply to ``method="lere"``; ``method="eureka"`` reads
    ``eureka_iterations`` / ``eureka_candidates`` instead (the paper's 5 and 16, following Eureka), so
    switching the method never silently keeps LERE's budget. Override either pair to change it.
    """

    method: str = param("lere", "reward-design method", choices=("lere", "eureka"))
    iterations: int = param(3, "I: LERE evolution rounds after the initial one", 0, None)
    candidates: int = param(3, "C: LERE reward candidates per round", 1, None)
    eureka_iterations: int = param(5, "EUREKA evolution rounds after the initial one", 0, None)
    eureka_candidates: int = param(16, "EUREKA reward candidates per round", 1, None)
    motion: str = param("fm", "execution model candidates train and are evaluated under (P1: fm, P0: im)",
                        choices=("fm", "im"))
    designer: str = param("offline", "who writes reward code", choices=("offline", "openai"))
    model: str = param("gpt-5.4", "chat model name for the openai designer")
    base_url: str = param("", "OpenAI-compatible endpoint ('' = the SDK default)")
    temperature: float = param(1.0, "sampling temperature", 0.0, 2.0)
    max_queries: int = param(200, "hard cap on LLM requests per run", 1, None)
    max_tokens_total: int = param(5_000_000, "hard cap on prompt+completion tokens per run", 1, None)
    max_reply_tokens: int = param(16_384, "max completion tokens per request, reasoning included (also "
                                  "reserved against max_tokens_total before sending)", 1, None)
    request_timeout: float = param(120.0, "per-request timeout [s]", 0.0, None, lo_open=True)
    max_retries: int = param(4, "retries on 408/429/5xx and timeouts", 0, 20)
    retry_backoff: float = param(2.0, "first retry delay, doubled per retry (Retry-After wins) [s]", 0.0, None)
    train_episodes: int = param(200, "MADDPG episodes per candidate", 1, None)
    eval_episodes: int = param(5, "evaluation episodes per trained candidate", 1, None)
    rlac_episodes_per_policy: int = param(4, "offline episodes per reference policy in the RLAC bank", 1, None)
    rlac_well_fraction: float = param(0.3, "top fraction of the bank by S_ep forming T_well (the bottom "
                                      "fraction forms T_poor)", 0.0, 0.5, lo_open=True)
    rlac_noise_std: float = param(0.3, "std of the Gaussian action noise of the noisy reference policies "
                                  "in the RLAC bank (action units)", 0.0, None, lo_open=True)
    micro_samples: int = param(5, "steps sampled at fixed intervals for micro feedback", 1, None)
    backend: str = param("local", "training backend", choices=("local", "ray"))
    address: str = param("", "Ray cluster address for backend='ray' ('' = start a local Ray)")
    workers: int = param(2, "parallel training jobs", 1, None)
    job_timeout: float = param(3600.0, "per-candidate training timeout [s]", 0.0, None, lo_open=True)
    relabel: bool = param(False, "train a round's candidates on one shared stream of transitions relabelled "
                          "under each reward (faster; not the paper's protocol, which is False: independent)")
    macro: bool = param(True, "use macro feedback (ablation: False)")
    micro: bool = param(True, "use micro feedback (ablation: False)")
    logic: bool = param(True, "use RLAC logic feedback (ablation: False)")
    context: bool = param(True, "keep the history context across rounds (ablation: False)")

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def rounds(self) -> int:
        """Evolution rounds after the initial one for the configured method."""
        return self.eureka_iterations if self.method == "eureka" else self.iterations

    @property
    def per_round(self) -> int:
        """Reward candidates per round for the configured method."""
        return self.eureka_candidates if self.method == "eureka" else self.candidates


@dataclass(frozen=True)
class LereConfig:
    """Everything a run needs: the scenario, the learner and the reward-evolution loop."""

    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    maddpg: MaddpgConfig = field(default_factory=MaddpgConfig)
    evolution: EvolutionConfig = field(default_factory=EvolutionConfig)

    def __post_init__(self) -> None:
        _validate(self)


# ----------------------------------------------------------------------------------------------
# dict / TOML conversion
# ----------------------------------------------------------------------------------------------
def config_to_dict(obj: Any) -> dict[str, Any]:
    """Nested plain dict of a parameter dataclass (tuples become lists, for TOML)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = config_to_dict(value)
        elif isinstance(value, tuple):
            out[f.name] = list(value)
        else:
            out[f.name] = value
    return out


def config_from_dict(cls: type, data: dict[str, Any], where: str = "") -> Any:
    """Build ``cls`` from a nested dict, rejecting unknown keys and coercing lists to tuples."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__} must be a table, got {type(data).__name__}")
    hints = _hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} in [{where or cls.__name__}]; valid keys: {sorted(names)}")
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        kind = hints[name]
        sub = f"{where}.{name}" if where else name
        if dataclasses.is_dataclass(kind):
            kwargs[name] = config_from_dict(kind, value, sub)
        elif typing.get_origin(kind) is tuple:
            if not isinstance(value, (list, tuple)):
                raise ConfigError(f"{sub} must be a list, got {value!r}")
            elem = typing.get_args(kind)[0]
            # TOML integers are valid floats; keep ints as they are for int tuples.
            kwargs[name] = tuple(float(v) if elem is float and isinstance(v, int) and not isinstance(v, bool)
                                 else v for v in value)
        elif kind is float and isinstance(value, int) and not isinstance(value, bool):
            kwargs[name] = float(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)


def load_config(path: str | os.PathLike[str] | None = None) -> LereConfig:
    """Read a TOML file into a validated :class:`LereConfig` (defaults for absent keys)."""
    if path is None:
        return LereConfig()
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {str(path)!r} is not valid TOML: {exc}") from exc
    return config_from_dict(LereConfig, data)


def save_config(config: LereConfig, path: str | os.PathLike[str]) -> None:
    """Write ``config`` as TOML, atomically; ``load_config`` reads it back to an equal object."""
    atomic_write_text(path, tomli_w.dumps(config_to_dict(config)))
