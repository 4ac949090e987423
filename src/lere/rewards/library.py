"""The named rewards of the paper as reward code texts (package data under ``library/``), and ``get_reward``.

Built-in rewards are plain reward code, screened like generated code; being the project's own, they are
evaluated in-process (:func:`~lere.rewards.loader.load_trusted`), not in a reward worker (docs/design.md
"Reward sandbox"). ``get_reward`` caches the screened objects (they are immutable).
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources
from types import MappingProxyType

from lere.rewards.hybrid import HybridReward
from lere.rewards.loader import load_reward, load_trusted

__all__ = ["NAMED_REWARDS", "REWARD_ALIASES", "get_reward", "reward_from_code"]

_FILES = ("human", "eureka", "lere_r0", "lere_r1", "lere_r2", "lere_r3", "only_global", "only_local")
REWARD_ALIASES = MappingProxyType({"lere_opt": "lere_r2"})
"""alias -> reward name (R^opt is the Iter-2 reward R_2^*)"""


def _read(stem: str) -> str:
    return resources.files("lere.rewards").joinpath("library", f"{stem}.py").read_text(encoding="utf-8")


NAMED_REWARDS: MappingProxyType[str, str] = MappingProxyType(
    {**{stem: _read(stem) for stem in _FILES}, **{alias: _read(target) for alias, target in REWARD_ALIASES.items()}})
"""name -> reward code text: human, eureka, lere_r0..lere_r3, lere_opt (= lere_r2), only_global, only_local"""


@lru_cache(maxsize=None)
def get_reward(name: str) -> HybridReward:
    """The screened :class:`HybridReward` of a named reward; an unknown name raises ValueError listing them."""
    if not isinstance(name, str) or name not in NAMED_REWARDS:
        raise ValueError(f"unknown reward {name!r}; valid names: {sorted(NAMED_REWARDS)}")
    return load_trusted(NAMED_REWARDS[name], name=name)


def reward_from_code(text: str, name: str | None = None) -> HybridReward:
    """Reward code text as a reward: exactly one of the project's own texts (:data:`NAMED_REWARDS`, e.g. a
    reproduction job's) in-process, any other code in its own worker (:func:`~lere.rewards.load_reward`)."""
    if isinstance(text, str) and text in NAMED_REWARDS.values():
        return load_trusted(text, name or "custom")
    return load_reward(text, name=name)
