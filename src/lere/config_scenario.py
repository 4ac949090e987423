"""The physical and task parameters: flight (``FlightParams``), radio (``RadioParams``) and the scenario
(``ScenarioConfig``), as frozen, validated dataclasses; users import them from :mod:`lere.config`.

Values come from the paper's Table "Default Simulation Parameters"; where the paper is silent the
defaults are the choices recorded in docs/design.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from lere.config_base import ConfigError, _validate, param

__all__ = ["FlightParams", "FLIGHT_PROFILES", "with_flight_profile", "RadioParams", "ScenarioConfig"]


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
    speed_cap: bool = param(True, "cap the horizontal speed command at max_speed_xy (False: no cap; max_speed_xy "
                            "stays the speed scale of observations and rewards)")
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
    position_action: str = param("displacement", "how a_q in [-1, 1]^3 names the target: 'displacement' (q_tgt = "
                                 "clip(q_act + a_q dq_max, Q), our choice) or 'absolute' (a_q spans Q: q_tgt = Q_low + "
                                 "(a_q + 1) / 2 (Q_high - Q_low), the paper's 'mapped to a target position in Q')",
                                 choices=("displacement", "absolute"))
    max_displacement: tuple[float, ...] = param((50.0, 50.0, 15.0), "dq_max: displacement per slot at |a|=1 [m] "
                                                "(position_action = 'displacement')",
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
    observe_flight_state: bool = param(True, "the observation shows the flight state (velocity, roll, pitch, body "
                                       "rates); False shows those entries as a hovering UAV's (zero), as under IM")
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
