"""Rewards: the paper's components, the hybrid template, the named rewards and screened loading of reward code.

>>> from lere.rewards import get_reward, synthetic_records
>>> r = get_reward("lere_opt")
>>> r.evaluate(synthetic_records(1)[0]).total.shape
(4,)

A reward is code text (docs/design.md "Reward code interface"): a literal ``WEIGHTS`` and
``global_terms(ctx)`` / ``local_terms(ctx)``; see :mod:`lere.rewards.components` for the terms and the
shaping constants, :mod:`lere.rewards.screening` for the screening rules and :mod:`lere.rewards.sandbox`
for the worker process that loaded reward code runs in.
"""

from lere.rewards.components import (
    BARRIER_FRACTION,
    BOUNDARY_MARGIN,
    EPS_CHI,
    EPS_SHARE,
    ETA_F,
    ETA_THETA,
    ETA_V,
    POSITION_ERROR_SCALE,
)
from lere.rewards.reward_context import COMPONENT_NAMES, ComponentLibrary, RewardContext, describe_context
from lere.rewards.hybrid import (
    EpisodeScores,
    HybridReward,
    RewardBreakdown,
    RewardEvaluationError,
    score_step,
    score_steps,
)
from lere.rewards.library import NAMED_REWARDS, REWARD_ALIASES, get_reward, reward_from_code
from lere.rewards.loader import (
    DEFAULT_MEMORY_MB,
    DEFAULT_TIMEOUT_S,
    default_check_records,
    load_reward,
)
from lere.rewards.module import RewardModule, parse_reward_module
from lere.rewards.sandbox import SandboxedReward
from lere.rewards.screening import MAX_REWARD, STAGES, RewardRejected
from lere.rewards.synthetic import synthetic_records
from lere.rewards.terms import STATE_METRICS, EpisodeTermStats, Moments, TermStatistics, state_metrics

__all__ = [
    "HybridReward", "SandboxedReward", "MAX_REWARD", "RewardBreakdown", "EpisodeScores", "RewardEvaluationError",
    "RewardRejected", "STAGES", "RewardContext", "ComponentLibrary", "COMPONENT_NAMES", "describe_context",
    "load_reward", "reward_from_code", "default_check_records", "DEFAULT_TIMEOUT_S", "DEFAULT_MEMORY_MB",
    "NAMED_REWARDS", "REWARD_ALIASES", "get_reward",
    "synthetic_records", "ETA_F", "ETA_V", "ETA_THETA", "EPS_CHI", "EPS_SHARE", "BOUNDARY_MARGIN",
    "BARRIER_FRACTION", "POSITION_ERROR_SCALE", "parse_reward_module", "RewardModule", "score_step", "score_steps",
    "TermStatistics", "Moments", "EpisodeTermStats", "STATE_METRICS", "state_metrics",
]
