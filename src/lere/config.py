"""Every parameter of the system in frozen, validated dataclasses, with TOML load/save.

Values come from the paper's Table "Default Simulation Parameters"; where the paper is silent the
defaults are the choices recorded in docs/design.md. Each field carries its unit, paper symbol and
allowed range in its metadata; ``__post_init__`` checks type, finiteness and range and names the
field in the error. A TOML file has the sections ``[scenario]``, ``[scenario.flight]``,
``[scenario.radio]``, ``[maddpg]`` and ``[evolution]``; unknown keys are rejected. The field machinery
lives in :mod:`lere.config_base` and the flight / radio / scenario dataclasses in :mod:`lere.config_scenario`;
this module holds the learner and evolution configs, the whole ``LereConfig`` and its TOML round trip, and
is the one place users import from.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from lere.config_base import ConfigError, _hints, _validate, is_integer, is_real, param
from lere.config_scenario import FLIGHT_PROFILES, FlightParams, RadioParams, ScenarioConfig, with_flight_profile
from lere.io import atomic_write_text

__all__ = [
    "ConfigError",
    "is_integer",
    "is_real",
    "FlightParams",
    "FLIGHT_PROFILES",
    "with_flight_profile",
    "apply_flight_profile",
    "RadioParams",
    "ScenarioConfig",
    "MaddpgConfig",
    "PaperConfig",
    "SharedConfig",
    "PAPER_MADDPG",
    "flat_config_dict",
    "EvolutionConfig",
    "LereConfig",
    "apply_ue_layout",
    "load_config",
    "read_config_data",
    "save_config",
    "config_from_dict",
    "config_to_dict",
]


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
# MADDPG (Section VI-B; Table)
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PaperConfig:
    """The fields only the paper's MADDPG reads (``MaddpgConfig.learner = "paper"``; ``lere.marl.maddpg``)."""

    actor_preact_reg: float = param(1e-3, "L2 weight on the actor's pre-tanh output in the actor loss (the "
                                    "original MADDPG code's regulariser; keeps tanh out of saturation)", 0.0, None)

    def __post_init__(self) -> None:
        _validate(self)


@dataclass(frozen=True)
class SharedConfig:
    """The fields only the shared learner reads (``MaddpgConfig.learner = "shared"``; ``lere.marl.shared_learner``):
    TD3's pieces, the prior the actions are residuals on and the anchor that holds them near it."""

    twin_critics: bool = param(True, "TD3 clipped double-Q: two critics, the target takes their minimum")
    policy_delay: int = param(2, "critic updates per actor and target update (TD3)", 1, None)
    critic_prefit_updates: int = param(0, "critic-only updates before the first actor update (the critic "
                                       "target still tracks the critic): the actor's first gradients then come from "
                                       "a critic fitted to the prior's data, not a random one; 0: from the first",
                                       0, None)
    target_noise_std: float = param(0.2, "target-policy smoothing noise std (TD3)", 0.0, None)
    target_noise_clip: float = param(0.5, "clip of the target-policy smoothing noise", 0.0, None)
    prior: str = param("kmeans-ppa", "the action prior the actor's output is a residual on, computed "
                       "from the agent's own observation: 'kmeans-ppa' (to my matched K-means centre, PPA power), "
                       "'lloyd-ppa' (Lloyd step to my Voronoi cell, PPA power; stops in the nearest local "
                       "optimum) or 'none'",
                       choices=("lloyd-ppa", "kmeans-ppa", "none"))
    prior_altitude: float = param(0.25, "the prior's altitude as a fraction of Q's altitude range "
                                  "(0 = z_min, 1 = z_max); the lloyd-ppa prior, and kmeans-ppa with "
                                  "prior_altitudes = 1", 0.0, 1.0)
    prior_altitudes: int = param(7, "(kmeans-ppa prior) common altitudes searched per layout, evenly "
                                 "spread over Q's range, as K-means-PPA does (highest PPA SE at the K-means "
                                 "centres; one search per layout); 1: the fixed prior_altitude", 1, 64)
    anchor_weight: float = param(0.02, "weight of the L2 anchor on the actor's residual (pre-tanh) "
                                 "against the Q term normalised by its mean magnitude (TD3+BC); it never "
                                 "decays, so the critic's gradient cannot walk the policy far off the prior "
                                 "(1.0 keeps the policy at the prior, 0.005 lets it drift below it)", 0.0, None)

    def __post_init__(self) -> None:
        _validate(self)


@dataclass(frozen=True)
class MaddpgConfig:
    """MADDPG hyper-parameters.

    ``learner`` picks the architecture. ``"shared"`` (the default, the one that learns the deployment
    within a 30-minute budget; docs/design.md "Learner") shares one actor and one agent-centred twin
    critic across the UAVs, adds TD3's clipped double-Q target, target-policy smoothing and delayed
    actor updates, and writes each action as a learned residual on a decentralized prior (the step
    toward the agent's own K-means centre, matched to the UAVs, and PPA power, both computed from the
    agent's own observation) held by a non-vanishing anchor. ``"paper"`` is Section VI-B literally: one actor and
    one critic per UAV on the global observation. :meth:`paper_maddpg` gives the paper's learner with the
    paper's Table values. The fields here are the training loop's and what both learners read; each learner's
    own fields are its section, named after it (``paper``: :class:`PaperConfig`, ``shared``:
    :class:`SharedConfig`; TOML ``[maddpg.shared]``), registered with the learner in ``lere.marl.LEARNERS``.
    """

    learner: str = param("shared", "architecture: 'shared' (shared actor / agent-centred twin critic, residual "
                         "heads on a K-means-PPA prior) or 'paper' (per-UAV actors and critics, Section VI-B)",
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
    num_envs: int = param(1, "training episodes stepped together in one UavCellFreeVecEnv: their transitions enter "
                          "the buffer in sub-environment order and the update schedule counts every one, so "
                          "updates per transition stay the same (a group of E episodes shares its first "
                          "episode's noise std); 1: one env per episode", 1, 1024)
    noise: str = param("ou", "exploration process: 'gaussian' (independent per step) or 'ou' (Ornstein-Uhlenbeck, "
                       "correlated over slots, so a position offset persists long enough for the flight "
                       "dynamics to act on it)", choices=("gaussian", "ou"))
    ou_theta: float = param(0.15, "OU mean-reversion rate per slot (noise='ou')", 0.0, 1.0, lo_open=True)
    noise_std_start: float = param(0.4, "initial exploration std (action units; the OU stationary std)", 0.0, None)
    noise_std_end: float = param(0.15, "final exploration std, the floor after the decay", 0.0, None)
    noise_decay_episodes: int = param(500, "episodes of linear decay from start to end std", 1, None)
    grad_clip: float = param(1.0, "gradient-norm clip for actor and critic", 0.0, None, lo_open=True)
    eval_every: int = param(25, "episodes between periodic evaluations", 1, None)
    eval_episodes: int = param(5, "episodes per periodic evaluation (fixed test seeds)", 1, None)
    checkpoint_every: int = param(10, "episodes between checkpoints", 1, None)
    episodes: int = param(600, "training episodes of a run when the caller gives none (the default learner: "
                          "about 15 min of one core; its test S_ep levels off after ~200)", 1, None)
    eval_seed: int = param(10_000, "first fixed test seed of the periodic evaluations (seeds s, s+1, ...)", 0, None)
    save_buffer: bool = param(True, "keep the replay buffer in checkpoints (a resumed run then equals an "
                              "uninterrupted one; without it the buffer refills from empty)")
    paper: PaperConfig = field(default_factory=PaperConfig)
    shared: SharedConfig = field(default_factory=SharedConfig)

    def __post_init__(self) -> None:
        _validate(self)
        if self.noise_std_end > self.noise_std_start:
            raise ConfigError(f"MaddpgConfig.noise_std_end = {self.noise_std_end} exceeds noise_std_start = "
                              f"{self.noise_std_start}; exploration noise decays")

    @classmethod
    def paper_maddpg(cls, **overrides: Any) -> MaddpgConfig:
        """Section VI-B's MADDPG with the paper's Table values (gamma 0.99, tau 0.001, batch 128, buffer 5e4,
        an update every step) and Gaussian exploration 0.3 -> 0.05 over 200 episodes after 1000 uniform steps."""
        return cls(**{**PAPER_MADDPG, **overrides})


PAPER_MADDPG: dict[str, Any] = {"learner": "paper", "gamma": 0.99, "tau": 0.001, "buffer_size": 50_000,
                                "batch_size": 128, "warmup_steps": 1_000, "update_every": 1, "noise": "gaussian",
                                "noise_std_start": 0.3, "noise_std_end": 0.05, "noise_decay_episodes": 200}
"""The MaddpgConfig fields that differ between the default (shared) learner and the paper's MADDPG:
Section VI-B's architecture with the Table's gamma, tau, buffer and batch, an update every step, and
Gaussian exploration; presets named 'paper' apply these."""


_FORMERLY_FLAT = ("paper", "shared")
"""the learner sections whose fields were MaddpgConfig's own before each learner had its config class"""


def flat_config_dict(config: LereConfig) -> dict[str, Any]:
    """:func:`config_to_dict` with the learner sections' fields merged into ``maddpg``: the form job keys,
    reproduction stamps and budget digests hash, equal to the one they hashed before the sections, so a stored
    study is neither retrained nor refused."""
    data = config_to_dict(config)
    for section in _FORMERLY_FLAT:
        data["maddpg"].update(data["maddpg"].pop(section))
    return data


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
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        # a key of this table that the file set is named as the file spells it, not as the dataclass field
        owner, _, key = (exc.field or "").partition(".")
        if owner == cls.__name__ and key.split("[")[0] in data:
            raise exc.named(f"[{where}] {key}" if where else key) from None
        raise


def load_config(path: str | os.PathLike[str] | None = None) -> LereConfig:
    """Read a TOML file into a validated :class:`LereConfig` (defaults for absent keys)."""
    if path is None:
        return LereConfig()
    data = read_config_data(path)
    try:
        return config_from_dict(LereConfig, data)
    except ConfigError as exc:
        raise ConfigError(f"config file {str(path)!r}: {exc}") from None


def read_config_data(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A config file's TOML as a plain dict (not yet validated)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {str(path)!r} is not valid TOML: {exc}") from exc
    return data


def save_config(config: LereConfig, path: str | os.PathLike[str]) -> None:
    """Write ``config`` as TOML, atomically; ``load_config`` reads it back to an equal object."""
    atomic_write_text(path, tomli_w.dumps(config_to_dict(config)))
