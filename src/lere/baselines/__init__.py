"""Non-learning reference policies evaluated with the same env and metrics as learned ones.

    from lere.baselines import POLICIES
    policy = POLICIES["kmeans-ppa"](seed=0)
    obs = env.reset_arrays(seed=1); policy.reset(env)
    obs, r, done, info = env.step_arrays(policy.act(obs, env))
"""

from __future__ import annotations

from collections.abc import Callable

from lere.baselines.kmeans_ppa import KMeansPPA, kmeans_targets, ppa_power
from lere.baselines.lloyd import LloydPPA, lloyd_targets
from lere.baselines.simple import HoverPolicy, RandomPolicy
from lere.env.policy import Policy

__all__ = ["KMeansPPA", "LloydPPA", "lloyd_targets", "RandomPolicy", "HoverPolicy", "POLICIES", "make_policy", "ppa_power", "kmeans_targets"]

POLICIES: dict[str, Callable[..., Policy]] = {
    "kmeans-ppa": KMeansPPA,
    "lloyd-ppa": LloydPPA,
    "random": RandomPolicy,
    "hover": HoverPolicy,
}
"""policy name -> factory; every factory accepts ``seed`` (int >= 0)"""


def make_policy(name: str, seed: int = 0) -> Policy:
    """``POLICIES[name](seed=seed)``; an unknown name raises ValueError listing the valid ones."""
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; valid: {sorted(POLICIES)}")
    return POLICIES[name](seed=seed)
