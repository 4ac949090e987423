"""Reward code in its own process: :class:`SandboxedReward` and its :class:`RewardWorker`.

See docs/design.md "Reward sandbox" (the threat model).

:func:`lere.rewards.load_reward` returns a :class:`SandboxedReward`: a :class:`~lere.rewards.HybridReward`
whose code is loaded, checked and evaluated only in a persistent worker process
(:mod:`lere.rewards._worker`), one per loaded reward. Arrays go in, rewards come back: one round trip per
slot (all agents, all terms) and one per logged episode. A slot's arrays are written into a file shared with
the worker (which maps it read-only), so that its message on the pipe is only the call's header. The parent
reads nothing back but a fixed layout of float64 values (checked again here: finite and within
:data:`~lere.rewards.screening.MAX_REWARD`) and JSON verdicts, and enforces a wall-clock deadline of its own on
every request (the call's limit plus :data:`KILL_GRACE_S`): past it the worker is killed, which ends what no
timer inside it can (a C-level computation, ``while True: try/finally: continue``). A worker that overran,
exceeded its memory, died or answered out of protocol is killed; the next call starts a fresh one and loads the
code again.
"""

from __future__ import annotations

import dataclasses
import json
import mmap
import operator
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import tempfile
import time
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lere.record import STEP_ARRAY_FIELDS, EpisodeRecord, StepRecord
from lere.rewards import hybrid
from lere.rewards.hybrid import EpisodeScores, HybridReward, RewardBreakdown, RewardEvaluationError
from lere.rewards.screening import MAX_REWARD, STAGES, RewardRejected, ScreenedCode, screen_static

__all__ = ["SandboxedReward", "RewardWorker", "WorkerFailure", "KILL_GRACE_S", "STARTUP_GRACE_S"]

KILL_GRACE_S = 1.0
"""how long past a call's own limit the parent waits before it kills the worker [s]"""
STARTUP_GRACE_S = 60.0
"""time the worker may take to start, import numpy and confine itself [s]"""
_HEADER = struct.Struct("<IB")
_STEP = struct.Struct("<dqq")  # the worker's layouts (lere.rewards._worker)
_EPISODE = struct.Struct("<dq")
# StepRecord's float fields travel in the call's header, its arrays (float64, C order: StepRecord makes
# them so) one after the other
_SCALAR_FIELDS = tuple(f.name for f in dataclasses.fields(StepRecord) if f.name in STEP_ARRAY_FIELDS
                       and f.type in ("float", float))
_ARRAY_FIELDS = tuple(name for name in STEP_ARRAY_FIELDS if name not in _SCALAR_FIELDS)
_STEP_HEAD = struct.Struct(_STEP.format + "d" * len(_SCALAR_FIELDS))
_MAX_VERDICT = 1 << 16
SHARED_BYTES = 64 << 20
"""capacity of the file that carries a step's arrays to the worker (virtual: only the pages written take
memory); the worker maps all of it before it confines itself, as a new map needs a new descriptor"""
# one C call each for what a step reads from its record (the per-call Python work runs on cold caches)
_record_arrays = operator.attrgetter(*_ARRAY_FIELDS)
_record_scalars = operator.attrgetter(*_SCALAR_FIELDS)
_shape = operator.attrgetter("shape")
_in_range = MAX_REWARD.__ge__  # of abs(value): False for NaN too


class WorkerFailure(Exception):
    """The worker overran, died or broke the protocol, and was killed: ``stage`` and ``reason``."""

    def __init__(self, stage: str, reason: str) -> None:
        super().__init__(reason)
        self.stage = stage
        self.reason = reason


def _source_root() -> str:
    import lere

    return str(Path(lere.__file__).resolve().parents[1])


def _worker_environment() -> dict[str, str]:
    """Only the variables that choose numpy's and the BLAS's kernels (OPENBLAS_CORETYPE picks other roundings
    than auto-detection), so that the worker's numbers are the parent's bit for bit; one thread."""
    env = {k: v for k, v in os.environ.items() if k.startswith(("OPENBLAS_", "MKL_", "NPY_"))}
    env.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})
    return env


class RewardWorker:
    """One worker process: started, confined and ready; :meth:`request` is one round trip under a deadline."""

    def __init__(self, memory_mb: float) -> None:
        # a step's arrays: a file that only the two processes hold (unlinked at once; in memory under /dev/shm),
        # the worker's descriptor read-only, so that no call through its map (madvise(MADV_REMOVE)) can change it
        fd, path = tempfile.mkstemp(prefix="lere-reward-", dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
        try:
            shared_fd = os.open(path, os.O_RDONLY)
        finally:
            os.unlink(path)
        self._shared_file = os.fdopen(fd, "r+b")
        self._shared_file.truncate(SHARED_BYTES)
        self._shared = mmap.mmap(fd, SHARED_BYTES)
        # -I: no PYTHONPATH, user site or current directory; the path to this package is set explicitly
        boot = (f"import sys; sys.path.insert(0, {_source_root()!r}); "
                "from lere.rewards._worker import main; main()")
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-I", "-c", boot, repr(float(memory_mb)), str(shared_fd), str(SHARED_BYTES)],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, close_fds=True,
                pass_fds=(shared_fd,), start_new_session=True, env=_worker_environment())
        except BaseException:
            self._shared.close()
            self._shared_file.close()
            raise
        finally:
            os.close(shared_fd)
        self._in = self.proc.stdin.fileno()
        self._out = self.proc.stdout.fileno()
        self._poll = select.poll()
        self._poll.register(self._out, select.POLLIN)
        kind, payload = self._receive(time.monotonic() + STARTUP_GRACE_S, _MAX_VERDICT, "start")
        if kind != b"R":
            self.kill()
            raise WorkerFailure("runtime", "the reward worker did not start")
        self.protections: dict[str, str] = json.loads(payload)
        """what confines the worker, in words (network namespace, seccomp, rlimits)"""

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        for pipe in (self.proc.stdin, self.proc.stdout):
            pipe.close()
        self._shared.close()
        self._shared_file.close()

    def set_layout(self, layout: bytes, n_bytes: int) -> None:
        """Send a record layout whose arrays take ``n_bytes`` (a layout message has no answer)."""
        if n_bytes > SHARED_BYTES:
            raise WorkerFailure("runtime", f"a step record of {n_bytes} bytes exceeds the {SHARED_BYTES} bytes "
                                           "shared with the worker")
        if hasattr(os, "posix_fallocate"):  # a full /dev/shm is then an error here, not a SIGBUS on writing
            try:
                os.posix_fallocate(self._shared_file.fileno(), 0, max(n_bytes, 1))
            except OSError as exc:
                raise WorkerFailure("runtime", f"could not reserve {n_bytes} bytes shared with the worker "
                                               f"({exc.strerror})") from None
        self.send(b"Y", layout)

    def write_arrays(self, arrays: Sequence[np.ndarray]) -> None:
        """A step's arrays (float64, C order) into the shared file, one after the other."""
        data = b"".join(arrays)
        self._shared[:len(data)] = data

    def send(self, kind: bytes, payload: bytes) -> None:
        """A request without an answer (the record layout)."""
        view = memoryview(_HEADER.pack(len(payload), kind[0]) + payload)
        try:
            while view:
                view = view[os.write(self._in, view):]
        except OSError:  # the worker died: the next read reports how
            pass

    def request(self, kind: bytes, payload: bytes, limit_s: float, max_reply: int) -> tuple[bytes, bytes]:
        """Send one request and wait for its answer at most ``limit_s`` + :data:`KILL_GRACE_S` seconds."""
        self.send(kind, payload)
        return self._receive(time.monotonic() + limit_s + KILL_GRACE_S, max_reply, "call")

    def _read(self, n: int, deadline: float, at_most: int = 0) -> bytes:
        """``n`` bytes, or up to ``at_most`` where that many are there already."""
        chunks, left, most = [], n, max(n, at_most)
        while left > 0:
            if not self._poll.poll(max(0, int((deadline - time.monotonic()) * 1000) + 1)):
                if time.monotonic() >= deadline:
                    self.kill()
                    raise WorkerFailure("timeout", "no answer before the parent's deadline; the worker was killed")
                continue
            chunk = os.read(self._out, most)
            if not chunk:
                self.proc.wait()
                code = self.proc.returncode
                self.kill()
                if code in (-signal.SIGXCPU, -signal.SIGKILL):
                    raise WorkerFailure("timeout", "the worker exceeded its CPU-time limit and was ended")
                raise WorkerFailure("runtime", f"the worker died (exit code {code})")
            chunks.append(chunk)
            left -= len(chunk)
            most -= len(chunk)
        return b"".join(chunks)

    def _receive(self, deadline: float, max_reply: int, what: str) -> tuple[bytes, bytes]:
        # the worker writes a message in one call: mostly one read has all of it
        data = self._read(_HEADER.size, deadline, _HEADER.size + max_reply)
        length, kind = _HEADER.unpack_from(data)
        if length > max(max_reply, _MAX_VERDICT) or len(data) > _HEADER.size + length:
            self.kill()
            raise WorkerFailure("runtime", f"the worker's answer to a {what} is out of protocol ({length} bytes)")
        rest = _HEADER.size + length - len(data)
        return bytes([kind]), data[_HEADER.size:] + (self._read(rest, deadline) if rest else b"")


def _close(slot: list[RewardWorker | None]) -> None:
    if slot[0] is not None:
        slot[0].kill()
        slot[0] = None


class SandboxedReward(HybridReward):
    """A :class:`~lere.rewards.HybridReward` whose code runs in a :class:`RewardWorker`; same interface.

    Build one with :func:`lere.rewards.load_reward`. The numbers are those of the in-process evaluation of
    the same code, bit for bit (the worker runs :meth:`HybridReward.compute` on the same float64 values).
    """

    def __init__(self, name: str, screened: ScreenedCode, check_records: Sequence[StepRecord], timeout_s: float,
                 memory_mb: float) -> None:
        super().__init__(name, screened.code, screened.weights, _unreachable, _unreachable)
        self._memory_mb = float(memory_mb)
        self._load_limit_s = float(timeout_s)
        self._gnames = tuple(k for k, _ in self._wg)
        self._lnames = tuple(k for k, _ in self._wl)
        self._slot: list[RewardWorker | None] = [None]
        self._shapes: tuple[tuple[int, ...], ...] | None = None
        weakref.finalize(self, _close, self._slot)
        try:
            self._start([dict(vars(r)) for r in check_records])
        except (WorkerFailure, _Verdict) as exc:
            self.close()
            stage = exc.stage if exc.stage in STAGES else "runtime"
            raise RewardRejected(stage, self._reason(stage, exc.reason), getattr(exc, "line", None)) from None

    @property
    def protections(self) -> dict[str, str]:
        """What confines the current worker, in words (starts one if none runs)."""
        return dict(self._worker().protections)

    @property
    def worker_pid(self) -> int | None:
        """The process id of the current worker (None when none runs)."""
        worker = self._slot[0]
        return worker.proc.pid if worker is not None else None

    def close(self) -> None:
        """End the worker (a later call starts a new one)."""
        _close(self._slot)

    def __reduce__(self) -> tuple[Any, ...]:
        return (_restore_sandboxed, (self._name, self._source, self._load_limit_s, self._memory_mb))

    def __repr__(self) -> str:
        return f"SandboxedReward({self._name!r}, global={dict(self._wg)}, local={dict(self._wl)})"

    # ---- the worker --------------------------------------------------------------------------------------
    def _reason(self, stage: str, reason: str) -> str:
        """The reason as the caller reads it: the memory limit and the load limit named."""
        if stage == "memory":
            return f"the reward exceeded the {self._memory_mb:g} MB memory limit"
        if stage == "timeout" and not reason.startswith("did not return"):
            return f"did not return within {self._load_limit_s:g} s on the check records ({reason})"
        return reason

    def _start(self, records: list[dict[str, Any]]) -> RewardWorker:
        worker = RewardWorker(self._memory_mb)
        self._slot[0] = worker
        self._shapes = None
        request = {"code": self._source, "name": self._name, "weights": {p: dict(t) for p, t in self._weights.items()},
                   "limit_s": self._load_limit_s, "records": records}
        kind, payload = self._ask(b"L", pickle.dumps(request, protocol=pickle.HIGHEST_PROTOCOL), self._load_limit_s,
                                  _MAX_VERDICT)
        if kind != b"J":
            self._fail_protocol(kind)
        return worker

    def _worker(self) -> RewardWorker:
        worker = self._slot[0]
        if worker is not None:  # one that died since is found out by the next read
            return worker
        try:
            return self._start([])  # a replacement: the module body again, the checks passed already
        except (WorkerFailure, _Verdict) as exc:
            raise RewardEvaluationError(f"reward {self._name!r}: could not be loaded again in a fresh worker: "
                                        f"{exc.reason}") from None

    def _ask(self, kind: bytes, payload: bytes, limit_s: float, max_reply: int) -> tuple[bytes, bytes]:
        """One round trip; a failure of the worker kills it (WorkerFailure), a verdict raises _Verdict."""
        worker = self._slot[0]
        try:
            answer, data = worker.request(kind, payload, limit_s, max_reply)
        except WorkerFailure:
            _close(self._slot)
            raise
        if answer == b"E":
            verdict = _Verdict.parse(data)
            if verdict.stage in ("timeout", "memory"):  # the code may be anywhere, its memory held: replace it
                _close(self._slot)
            raise verdict
        return answer, data

    def _fail_protocol(self, kind: bytes) -> None:
        _close(self._slot)
        raise WorkerFailure("runtime", f"the worker answered {kind!r}, out of protocol")

    def _values(self, kind: bytes, payload: bytes, limit_s: float, n_values: int) -> np.ndarray:
        answer, data = self._ask(kind, payload, limit_s, 8 * n_values)
        if answer != b"F" or len(data) != 8 * n_values:
            self._fail_protocol(answer)
        values = np.frombuffer(data, np.float64)  # read-only, a view of the answer's bytes
        # the worker checks too; the parent trusts only itself (in Python: a few values, cheaper than numpy)
        if not all(map(_in_range, map(abs, values.tolist()))):
            _close(self._slot)
            raise WorkerFailure("output", f"the worker returned values outside [-{MAX_REWARD:g}, {MAX_REWARD:g}]")
        return values

    def _send_layout(self, shapes: tuple[tuple[int, ...], ...]) -> None:
        """The arrays' per-slot shapes, sent when they change."""
        if shapes != self._shapes:
            self._slot[0].set_layout(pickle.dumps((_SCALAR_FIELDS, tuple(zip(_ARRAY_FIELDS, shapes)))),
                                     8 * sum(int(np.prod(shape)) for shape in shapes))
            self._shapes = shapes

    def _error(self, exc: Exception, where: str, limit_s: float) -> RewardEvaluationError:
        if isinstance(exc, _Verdict):
            stage, reason, line = exc.stage, exc.reason, exc.line
        else:
            stage, reason, line = exc.stage, exc.reason, None
        if stage == "timeout":
            reason = f"did not return within {limit_s:g} s per step and was stopped ({reason})"
        text = f" (line {line})" if line is not None else ""
        return RewardEvaluationError(f"reward {self._name!r} {where}{text}: {self._reason(stage, reason)}")

    # ---- the interface -----------------------------------------------------------------------------------
    def evaluate(self, record: StepRecord) -> RewardBreakdown:
        """Score one step in the worker: one round trip (raises RewardEvaluationError naming the reward)."""
        if not isinstance(record, StepRecord):
            raise ValueError(f"record must be a StepRecord, got {type(record).__name__}")
        limit_s = float(hybrid.STEP_TIME_LIMIT_S)  # read per call: a caller may change the module's limit
        n_uavs = int(record.q_act.shape[0])
        arrays = _record_arrays(record)
        try:
            worker = self._worker()
            self._send_layout(tuple(map(_shape, arrays)))
            worker.write_arrays(arrays)  # float64, C order (StepRecord makes them so) and of the layout's shapes
            header = _STEP_HEAD.pack(limit_s, int(record.t), int(record.n_slots), *_record_scalars(record))
            out = self._values(b"S", header, limit_s, n_uavs * (1 + len(self._lnames)) + len(self._gnames))
        except (WorkerFailure, _Verdict) as exc:
            raise self._error(exc, f"at slot t={record.t}", limit_s) from None
        n_global = len(self._gnames)
        local = out[n_uavs + n_global:]
        return RewardBreakdown(
            total=out[:n_uavs], global_terms=dict(zip(self._gnames, out[n_uavs:n_uavs + n_global].tolist())),
            local_terms={k: local[i * n_uavs:(i + 1) * n_uavs] for i, k in enumerate(self._lnames)},
            weights=self._weights)

    def _rows(self, arrays: dict[str, np.ndarray], n_slots: int, n_uavs: int, what: str) -> np.ndarray:
        """The worker's (T, M + G + L*M) values for stacked slots: one round trip."""
        limit_s = float(hybrid.STEP_TIME_LIMIT_S)
        width = n_uavs * (1 + len(self._lnames)) + len(self._gnames)
        try:
            self._worker()
            self._send_layout(tuple(tuple(arrays[name].shape[1:]) for name in _ARRAY_FIELDS))
            payload = b"".join([_EPISODE.pack(limit_s, n_slots),
                                *(np.ascontiguousarray(arrays[name], np.int64).data for name in ("t", "n_slots")),
                                *(np.ascontiguousarray(arrays[name], np.float64).data
                                  for name in (*_SCALAR_FIELDS, *_ARRAY_FIELDS))])
            return self._values(b"P", payload, limit_s * max(n_slots, 1), n_slots * width).reshape(n_slots, width)
        except _Verdict as exc:
            slot = exc.slot if exc.slot is not None and 0 <= exc.slot < n_slots else 0
            raise self._error(exc, f"at slot t={int(arrays['t'][slot])}", limit_s) from None
        except WorkerFailure as exc:
            raise self._error(exc, what, limit_s) from None

    def evaluate_many(self, records: Sequence[StepRecord]) -> list[RewardBreakdown]:
        """:meth:`evaluate` of each record (one slot of several episodes) in one round trip."""
        records = list(records)
        if len(records) < 2 or len({r.q_act.shape + r.se.shape for r in records}) > 1:
            return [self.evaluate(record) for record in records]
        arrays = {name: np.stack([getattr(r, name) for r in records]) for name in STEP_ARRAY_FIELDS}
        arrays["t"] = np.array([r.t for r in records], dtype=np.int64)
        arrays["n_slots"] = np.array([r.n_slots for r in records], dtype=np.int64)
        n_uavs = int(records[0].q_act.shape[0])
        rows = self._rows(arrays, len(records), n_uavs, f"scoring {len(records)} step records")
        n_global = len(self._gnames)
        return [RewardBreakdown(
            total=row[:n_uavs], global_terms=dict(zip(self._gnames, row[n_uavs:n_uavs + n_global].tolist())),
            local_terms={k: row[n_uavs + n_global + i * n_uavs:n_uavs + n_global + (i + 1) * n_uavs]
                         for i, k in enumerate(self._lnames)},
            weights=self._weights) for row in rows]

    def score_episode(self, episode: EpisodeRecord) -> EpisodeScores:
        """Re-score a logged episode in the worker: one round trip for all its slots."""
        if not isinstance(episode, EpisodeRecord):
            raise ValueError(f"episode must be an EpisodeRecord, got {type(episode).__name__}")
        n_slots = len(episode)
        n_uavs = int(episode.arrays["q_act"].shape[1])
        out = self._rows(dict(episode.arrays), n_slots, n_uavs, f"scoring {n_slots} slots")
        n_global = len(self._gnames)
        return EpisodeScores(
            rewards=out[:, :n_uavs].copy(),
            global_terms={k: out[:, n_uavs + i].copy() for i, k in enumerate(self._gnames)},
            local_terms={k: out[:, n_uavs + n_global + i * n_uavs:n_uavs + n_global + (i + 1) * n_uavs].copy()
                         for i, k in enumerate(self._lnames)},
            weights=self._weights)


class _Verdict(Exception):
    """The worker's verdict on a call: stage, reason, line and (for an episode) the slot."""

    def __init__(self, stage: str, reason: str, line: int | None, slot: int | None) -> None:
        super().__init__(reason)
        self.stage, self.reason, self.line, self.slot = stage, reason, line, slot

    @classmethod
    def parse(cls, data: bytes) -> _Verdict:
        try:
            raw = json.loads(data)
        except ValueError:
            raw = {}
        raw = raw if isinstance(raw, dict) else {}
        stage = raw.get("stage") if raw.get("stage") in STAGES else "runtime"
        reason = str(raw.get("reason", "no reason given"))[:1000]
        line, slot = raw.get("line"), raw.get("slot")
        return cls(stage, reason, line if type(line) is int else None, slot if type(slot) is int else None)


def _unreachable(ctx: Any) -> Any:
    raise RuntimeError("a sandboxed reward's code runs in its worker process only")


def _restore_sandboxed(name: str, source: str, timeout_s: float, memory_mb: float) -> SandboxedReward:
    """Unpickling: the static stages again and the module body in a worker of this process (the checks on
    records passed when the reward was first loaded)."""
    return SandboxedReward(name, screen_static(source), (), timeout_s, memory_mb)
