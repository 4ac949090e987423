"""``load_reward``: reward code text -> screened :class:`HybridReward`, or a typed :class:`RewardRejected`.

Static stages run here (:func:`lere.rewards.screening.screen_static`); the dynamic stages run the
candidate in a fresh child interpreter (``python -m lere.rewards._child``) under an address-space limit,
a CPU-time limit and a wall-clock timer, on the check records (by default
``synthetic_records(8, 4, 10, seed=0)``). Only a verdict in JSON comes back (the parent never unpickles
anything the child produced). After the child accepts, the code is executed in-process with restricted
builtins and evaluated once more on the first check record.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

from lere.record import StepRecord
from lere.rewards.hybrid import HybridReward, RewardEvaluationError
from lere.rewards.screening import STAGES, RewardRejected, exec_restricted, screen_static
from lere.rewards.synthetic import synthetic_records

__all__ = ["load_reward", "default_check_records", "DEFAULT_TIMEOUT_S", "DEFAULT_MEMORY_MB",
           "STARTUP_GRACE_S"]

DEFAULT_TIMEOUT_S = 5.0
"""wall-clock limit of the candidate's run on all check records [s]"""
DEFAULT_MEMORY_MB = 512.0
"""address space the candidate may add on top of the child interpreter's own [MiB]"""
STARTUP_GRACE_S = 60.0
"""extra time the parent allows for the child interpreter to start and import numpy [s]"""
_N_DEFAULT_RECORDS = 8


@lru_cache(maxsize=1)
def _default_records() -> tuple[StepRecord, ...]:
    return tuple(synthetic_records(_N_DEFAULT_RECORDS, n_uavs=4, n_ues=10, seed=0))


def default_check_records() -> list[StepRecord]:
    """The built-in check set: ``synthetic_records(8, n_uavs=4, n_ues=10, seed=0)``."""
    return list(_default_records())


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    # one BLAS thread: small arrays only, and a smaller address space to cap
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        env[var] = "1"
    src = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _run_child(code: str, weights: dict, records: Sequence[StepRecord], timeout_s: float,
               memory_mb: float) -> None:
    payload = {"code": code, "weights": weights, "records": [dict(vars(r)) for r in records],
               "timeout_s": timeout_s, "memory_mb": memory_mb}
    with tempfile.TemporaryDirectory(prefix="lere-reward-") as tmp:
        payload_path = Path(tmp) / "payload.pkl"
        result_path = Path(tmp) / "result.json"
        payload_path.write_bytes(pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL))
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "lere.rewards._child", str(payload_path), str(result_path)],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                env=_child_env(), timeout=timeout_s + STARTUP_GRACE_S, check=False)
        except subprocess.TimeoutExpired:  # subprocess.run has killed the child
            raise RewardRejected("timeout", f"the reward did not finish within {timeout_s} s (killed)") from None
        if not result_path.is_file():
            stderr = proc.stderr.decode("utf-8", "replace")
            if proc.returncode in (-9, -24):  # RLIMIT_CPU: SIGXCPU at the soft limit, SIGKILL at the hard one
                raise RewardRejected("timeout", f"the reward exceeded its CPU-time limit ({timeout_s} s)")
            if "MemoryError" in stderr:
                raise RewardRejected("memory", f"the reward exceeded the {memory_mb} MB memory limit")
            tail = stderr.strip().splitlines()[-1:] or ["no output"]
            raise RewardRejected("runtime", f"the check process died (exit code {proc.returncode}): {tail[0]}")
        verdict = json.loads(result_path.read_text(encoding="utf-8"))
    if not verdict.get("ok"):
        stage = verdict.get("stage")
        line = verdict.get("line")
        raise RewardRejected(stage if stage in STAGES else "runtime", str(verdict.get("reason")),
                             line if isinstance(line, int) else None)


def load_reward(text: str, name: str | None = None, check_records: Sequence[StepRecord] | None = None,
                timeout_s: float = DEFAULT_TIMEOUT_S, memory_mb: float = DEFAULT_MEMORY_MB) -> HybridReward:
    """Screen reward code ``text`` and return it as a :class:`HybridReward`.

    ``text`` is the code, or markdown holding exactly one fenced python block. ``check_records``
    (default :func:`default_check_records`) are the records the candidate must score with finite
    values of the right shapes, within ``timeout_s`` seconds and ``memory_mb`` MiB in a child process.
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
    _run_child(screened.code, screened.weights, records, float(timeout_s), float(memory_mb))
    try:
        global_fn, local_fn = exec_restricted(screened.code)
    except Exception as exc:  # the child accepted it, so this is an environment difference; still a verdict
        raise RewardRejected("runtime", f"{type(exc).__name__} when loading in-process: {exc}") from None
    reward = HybridReward(name or "custom", screened.code, screened.weights, global_fn, local_fn)
    try:
        reward.evaluate(records[0])
    except RewardEvaluationError as exc:
        raise RewardRejected("runtime", f"in-process check failed: {exc}") from None
    return reward
