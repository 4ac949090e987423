"""Child process of :func:`lere.rewards.load_reward`: run screened reward code on check records, with limits.

Invoked as ``python -m lere.rewards._child PAYLOAD RESULT``. ``PAYLOAD`` is a pickle written by the parent
(trusted: code text, weights, record fields, limits); ``RESULT`` receives a JSON verdict. After the
imports the child caps its address space (RLIMIT_AS = current size + ``memory_mb``), its CPU time
(RLIMIT_CPU, a kill backstop for loops inside C code) and arms a wall-clock timer whose exception derives
from BaseException, which screened code cannot catch (bare ``except`` and ``BaseException`` are banned).
The parent additionally kills the process when its own wall-clock backstop expires.
"""

from __future__ import annotations

import json
import math
import pickle
import signal
import sys
import traceback
from typing import Any

import numpy as np

from lere.rewards.reward_context import RewardContext
from lere.rewards.screening import RewardRejected, check_accumulation, check_terms, exec_restricted


class _TimeLimit(BaseException):
    """Raised by the wall-clock timer; not an Exception, so reward code cannot swallow it."""


def _on_alarm(signum: int, frame: Any) -> None:
    raise _TimeLimit


def _reward_line(exc: BaseException) -> int | None:
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if f.filename == "<reward>"]
    return frames[-1].lineno if frames else None


def _vm_size_bytes() -> int | None:
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def _set_limits(memory_mb: float, timeout_s: float) -> None:
    try:
        import resource
    except ImportError:  # not POSIX: only the parent's wall-clock kill applies
        return
    def lower(limit: int, soft: int, hard: int) -> None:
        _, old_hard = resource.getrlimit(limit)
        if old_hard != resource.RLIM_INFINITY:  # never ask for more than an outer ulimit allows
            soft, hard = min(soft, old_hard), min(hard, old_hard)
        resource.setrlimit(limit, (soft, hard))

    size = _vm_size_bytes()
    if size is not None:
        cap = size + int(memory_mb * 2**20)
        lower(resource.RLIMIT_AS, cap, cap)
    used = resource.getrusage(resource.RUSAGE_SELF)
    cpu_soft = int(math.ceil(used.ru_utime + used.ru_stime + timeout_s)) + 2
    lower(resource.RLIMIT_CPU, cpu_soft, cpu_soft + 2)


def _run(payload: dict[str, Any]) -> dict[str, Any]:
    weights = payload["weights"]
    try:
        global_fn, local_fn = exec_restricted(payload["code"])
        for i, fields in enumerate(payload["records"]):
            for value in fields.values():
                if isinstance(value, np.ndarray):
                    value.setflags(write=False)  # unpickled arrays are writable; the records are not
            ctx = RewardContext(fields)
            with np.errstate(all="ignore"):
                g = global_fn(ctx)
                loc = local_fn(ctx)
            try:
                check_accumulation(*check_terms(g, loc, weights, ctx.M), weights)
            except RewardRejected as exc:
                return {"ok": False, "stage": "output", "reason": f"check record {i}: {exc.reason}", "line": None}
    except _TimeLimit:
        return {"ok": False, "stage": "timeout",
                "reason": f"the reward did not finish within {payload['timeout_s']} s on the check records",
                "line": None}
    except MemoryError as exc:
        return {"ok": False, "stage": "memory",
                "reason": f"the reward exceeded the {payload['memory_mb']} MB memory limit", "line": _reward_line(exc)}
    except RecursionError as exc:
        return {"ok": False, "stage": "runtime", "reason": "RecursionError: maximum recursion depth exceeded",
                "line": _reward_line(exc)}
    except Exception as exc:  # any error of the candidate code is a verdict, not a crash
        text = str(exc)
        if len(text) > 300:
            text = text[:300] + "..."
        return {"ok": False, "stage": "runtime", "reason": f"{type(exc).__name__}: {text}",
                "line": _reward_line(exc)}
    return {"ok": True, "n_records": len(payload["records"])}


def main(argv: list[str]) -> int:
    payload_path, result_path = argv
    with open(payload_path, "rb") as fh:
        payload = pickle.load(fh)
    _set_limits(payload["memory_mb"], payload["timeout_s"])
    signal.signal(signal.SIGALRM, _on_alarm)
    # re-fire every 50 ms so a 'finally:' loop cannot outlive the limit
    signal.setitimer(signal.ITIMER_REAL, payload["timeout_s"], 0.05)
    try:
        try:
            verdict = _run(payload)
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
    except _TimeLimit:  # the timer fired outside the candidate's own frames
        verdict = {"ok": False, "stage": "timeout",
                   "reason": f"the reward did not finish within {payload['timeout_s']} s", "line": None}
    text = json.dumps(verdict)
    with open(result_path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
