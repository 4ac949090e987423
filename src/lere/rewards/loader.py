"""``load_reward``: reward code text -> screened :class:`SandboxedReward`, or a typed :class:`RewardRejected`.

Static stages run here (:func:`lere.rewards.screening.screen_static`); the dynamic stages run the
candidate in its own worker process (:mod:`lere.rewards.sandbox`, docs/design.md "Reward sandbox") on the
check records (by default ``synthetic_records(8, 4, 10, seed=0)``), and that same worker then evaluates
the reward for as long as it is used: the code never runs in the calling process. :func:`load_trusted`
is the in-process path of the project's own reward texts (:data:`lere.rewards.NAMED_REWARDS`);
:func:`lere.rewards.library.reward_from_code` picks between the two for a job's code text.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

from lere.record import StepRecord
from lere.rewards.hybrid import HybridReward, RewardEvaluationError
from lere.rewards.sandbox import STARTUP_GRACE_S, SandboxedReward
from lere.rewards.screening import RewardRejected, exec_restricted, screen_static
from lere.rewards.synthetic import synthetic_records

__all__ = ["load_reward", "load_trusted", "default_check_records", "DEFAULT_TIMEOUT_S",
           "DEFAULT_MEMORY_MB", "STARTUP_GRACE_S"]

DEFAULT_TIMEOUT_S = 5.0
"""wall-clock limit of the candidate's module body and its run on all check records [s]"""
DEFAULT_MEMORY_MB = 512.0
"""address space the candidate may add on top of its worker interpreter's own [MiB], for the worker's life"""
_N_DEFAULT_RECORDS = 8


@lru_cache(maxsize=1)
def _default_records() -> tuple[StepRecord, ...]:
    return tuple(synthetic_records(_N_DEFAULT_RECORDS, n_uavs=4, n_ues=10, seed=0))


def default_check_records() -> list[StepRecord]:
    """The built-in check set: ``synthetic_records(8, n_uavs=4, n_ues=10, seed=0)``."""
    return list(_default_records())


def load_reward(text: str, name: str | None = None, check_records: Sequence[StepRecord] | None = None,
                timeout_s: float = DEFAULT_TIMEOUT_S, memory_mb: float = DEFAULT_MEMORY_MB) -> SandboxedReward:
    """Screen reward code ``text`` and return it as a :class:`SandboxedReward` (a :class:`HybridReward`).

    ``text`` is the code, or markdown holding exactly one fenced python block. ``check_records``
    (default :func:`default_check_records`) are the records the candidate must score with finite
    values of the right shapes, within ``timeout_s`` seconds, in its worker, whose address space may grow
    by ``memory_mb`` MiB for as long as it lives.
    Raises :class:`RewardRejected` with ``stage``, ``reason`` and ``line``; bad arguments raise ValueError.
    """
    for arg, value in (("timeout_s", timeout_s), ("memory_mb", memory_mb)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise ValueError(f"{arg} must be a finite number > 0, got {value!r}")
    if name is not None and (not isinstance(name, str) or not name):
        raise ValueError(f"name must be a non-empty string or None, got {name!r}")
    if check_records is None:
        records: Sequence[StepRecord] = _default_records()
    else:
        records = list(check_records)
        if not records:
            raise ValueError("check_records must hold at least one StepRecord (or be None for the built-in set)")
        bad = [i for i, r in enumerate(records) if not isinstance(r, StepRecord)]
        if bad:
            raise ValueError(f"check_records[{bad[0]}] is not a StepRecord")
    screened = screen_static(text)
    return SandboxedReward(name or "custom", screened, records, float(timeout_s), float(memory_mb))


def load_trusted(text: str, name: str) -> HybridReward:
    """The project's own reward code, screened and evaluated in this process (no worker, no limits beyond
    the per-step timer): for :data:`lere.rewards.NAMED_REWARDS` only."""
    screened = screen_static(text)
    global_fn, local_fn = exec_restricted(screened.code)
    reward = HybridReward(name, screened.code, screened.weights, global_fn, local_fn)
    for record in _default_records():
        try:
            reward.evaluate(record)
        except RewardEvaluationError as exc:
            raise RewardRejected("runtime", f"check failed: {exc}") from None
    return reward

