"""The reward worker: the process in which reward code is loaded and evaluated (docs/design.md "Reward sandbox").

Started by :class:`lere.rewards.sandbox.RewardWorker` as ``python -I -c ...`` with an empty environment;
it imports what it needs, confines itself (:func:`confine`: no network namespace, a seccomp filter, resource
limits), reports the protections that hold and then serves one reward: LOAD (module body and check records),
STEP (one slot) and EPISODE (all slots of a logged episode). Reward code sees read-only facades of numpy and
math (:class:`ReadOnlyModule`) and records whose arrays are read-only views of immutable bytes. Every call
re-arms a wall-clock timer (re-firing every :data:`REFIRE_S`, so a ``finally:`` loop is interrupted again)
and the per-call CPU-time limit; a call during which the timer fired is a timeout even when the code
swallowed the exception (``finally: return``). What no interpreter-level timer can stop (a C-level loop,
``while True: try/finally: continue``) the parent ends by killing this process.

Messages are ``<length u32><kind u8><payload>`` on fd 0 (in) and a private duplicate of fd 1 (out); only
bytes of a fixed layout and JSON go back to the parent. A step's arrays do not travel on the pipe: the parent
writes them into a shared file (its descriptor and size are the command line's second and third arguments),
which this process maps read-only before it confines itself, so that the record's arrays are views built once
per layout and the STEP message holds only the call's header.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import json
import math
import mmap
import os
import pickle
import resource
import signal
import struct
import sys
import time
import traceback
import types
from collections.abc import Mapping
from typing import Any

import numpy as np

from lere.rewards.reward_context import RewardContext
from lere.rewards.hybrid import HybridReward
from lere.rewards.screening import FORBIDDEN_ATTRS, RewardRejected, exec_restricted

__all__ = ["ReadOnlyModule", "read_only_modules", "main"]

REFIRE_S = 0.05
"""interval at which an expired call's timer fires again [s]"""
_HEADER = struct.Struct("<IB")
_STEP = struct.Struct("<dqq")  # limit [s], t, n_slots
_EPISODE = struct.Struct("<dq")  # limit [s], T
# numpy loads these submodules on first access, which needs files this process can no longer open
_LAZY_NUMPY = ("linalg", "fft", "polynomial", "ma", "emath", "char", "rec", "strings", "exceptions", "dtypes")
# syscalls that reward code (or a hole in the screen) could use to reach the network, other processes or the
# file system; each fails with EPERM (setrlimit stays allowed: the per-call CPU limit is re-armed with it)
_DENIED_SYSCALLS = (
    "socket", "socketpair", "connect", "bind", "listen", "accept", "accept4", "sendto", "sendmsg", "sendmmsg",
    "execve", "execveat", "fork", "vfork", "clone", "clone3", "ptrace", "kill", "process_vm_readv",
    "process_vm_writev", "unlink", "unlinkat", "rename", "renameat", "renameat2", "mkdir", "mkdirat", "rmdir",
    "chmod", "fchmod", "fchmodat", "chown", "fchown", "lchown", "fchownat", "truncate", "link", "linkat",
    "symlink", "symlinkat", "mount", "umount2", "unshare", "setns",
)


class ReadOnlyModule(types.ModuleType):
    """A module's public attributes (submodules as facades, containers as frozen copies); nothing can be set."""

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"module '{self.__name__}' is read-only in reward code (cannot set '{name}')")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"module '{self.__name__}' is read-only in reward code (cannot delete '{name}')")


def _frozen_value(value: Any, facades: dict[int, ReadOnlyModule]) -> Any:
    if isinstance(value, types.ModuleType):
        return _facade(value, facades)
    if isinstance(value, dict):
        return types.MappingProxyType({k: _frozen_value(v, facades) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return tuple(_frozen_value(v, facades) for v in value)
    if isinstance(value, set):
        return frozenset(value)
    return value


def _facade(module: types.ModuleType, facades: dict[int, ReadOnlyModule]) -> ReadOnlyModule:
    if id(module) in facades:  # numpy's submodules refer to each other
        return facades[id(module)]
    facade = ReadOnlyModule(module.__name__)
    facades[id(module)] = facade
    table = {}
    for name in dir(module):
        if name.startswith("_") or name in FORBIDDEN_ATTRS:
            continue  # reward code may not name them; the facade does not even hold them
        try:
            value = getattr(module, name)
        except (AttributeError, ImportError):  # deprecated or removed aliases raise on access
            continue
        if isinstance(value, types.ModuleType) and value.__name__.split(".")[0] not in ("numpy", "math"):
            continue
        table[name] = _frozen_value(value, facades)
    vars(facade).update(table)  # the facade's own dictionary, past its __setattr__
    return facade


def read_only_modules() -> dict[str, ReadOnlyModule]:
    """The modules reward code may import, as read-only facades: ``{"numpy": ..., "math": ...}``."""
    for name in _LAZY_NUMPY:
        getattr(np, name, None)
    facades: dict[int, ReadOnlyModule] = {}
    return {"numpy": _facade(np, facades), "math": _facade(math, facades)}


# ---- confinement ---------------------------------------------------------------------------------------
def _seccomp() -> str:
    """Install a seccomp filter through libseccomp; returns what holds, in words."""
    path = ctypes.util.find_library("seccomp")
    if path is None:
        return "not installed (libseccomp not found)"
    lib = ctypes.CDLL(path)
    lib.seccomp_init.restype = ctypes.c_void_p
    lib.seccomp_init.argtypes = [ctypes.c_uint32]
    lib.seccomp_syscall_resolve_name.argtypes = [ctypes.c_char_p]
    lib.seccomp_rule_add.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_int, ctypes.c_uint]
    lib.seccomp_load.argtypes = [ctypes.c_void_p]
    lib.seccomp_release.argtypes = [ctypes.c_void_p]
    allow, deny = 0x7FFF0000, 0x00050000 | 1  # SCMP_ACT_ALLOW, SCMP_ACT_ERRNO(EPERM)
    filt = lib.seccomp_init(allow)
    if not filt:
        return "not installed (seccomp_init failed)"
    try:
        denied = []
        for name in _DENIED_SYSCALLS:
            number = lib.seccomp_syscall_resolve_name(name.encode())
            if number >= 0 and lib.seccomp_rule_add(filt, deny, number, 0) == 0:
                denied.append(name)
        if lib.seccomp_load(filt) != 0:
            return "not installed (seccomp_load failed)"
    finally:
        lib.seccomp_release(filt)
    return f"installed: {len(denied)} syscalls fail with EPERM (sockets, exec, fork/clone, kill, file changes)"


def _network_namespace() -> str:
    libc = ctypes.CDLL(None, use_errno=True)
    for flags, how in ((0x40000000, "a new network namespace"),
                       (0x10000000 | 0x40000000, "a new user and network namespace")):
        if libc.unshare(flags) == 0:  # CLONE_NEWNET (| CLONE_NEWUSER where unprivileged)
            return f"{how} (no interfaces but a down loopback)"
    return f"not available ({os.strerror(ctypes.get_errno())})"


def _lower(limit: int, soft: int, hard: int) -> None:
    old_soft, old_hard = resource.getrlimit(limit)
    if old_hard != resource.RLIM_INFINITY:  # never ask for more than an outer limit allows
        soft, hard = min(soft, old_hard), min(hard, old_hard)
    resource.setrlimit(limit, (soft, hard))


def _vm_size() -> int:
    with open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    raise OSError("VmSize missing from /proc/self/status")


def confine(memory_mb: float) -> tuple[int, dict[str, str]]:
    """Move the protocol's output to a private descriptor, then confine this process; returns that
    descriptor and the protections in words."""
    out = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # a stray print (numpy's, Python's) must not corrupt the protocol
    os.close(devnull)
    held = {"network namespace": _network_namespace()}
    try:
        held["seccomp"] = _seccomp()
    except OSError as exc:
        held["seccomp"] = f"not installed ({exc})"
    cap = _vm_size() + int(memory_mb * 2**20)
    _lower(resource.RLIMIT_AS, cap, cap)
    _lower(resource.RLIMIT_CORE, 0, 0)
    _lower(resource.RLIMIT_FSIZE, 0, 0)
    _lower(resource.RLIMIT_NPROC, 0, 0)
    probe = os.open(os.devnull, os.O_RDONLY)  # the lowest free descriptor: no file or socket beyond it
    os.close(probe)
    _lower(resource.RLIMIT_NOFILE, probe, probe)
    held["rlimits"] = (f"address space {memory_mb:g} MiB over the interpreter's, no core or written files, "
                       f"{probe} file descriptors (no new file or socket), no new processes"
                       + (" (RLIMIT_NPROC: not enforced for root)" if os.geteuid() == 0 else "")
                       + ", CPU time per call")
    return out, held


# ---- per-call limits -----------------------------------------------------------------------------------
class _TimeLimit(BaseException):
    """Raised by the call timer; not an Exception, so reward code (which may not name BaseException) cannot catch it."""


class _Timer:
    """The wall-clock timer and the CPU-time limit of one call, re-armed for every call."""

    def __init__(self) -> None:
        self.armed = False
        self.fired = False
        self.cpu_hard = resource.getrlimit(resource.RLIMIT_CPU)[1]
        self.cpu_soft = -1  # the soft limit last set: setrlimit again only when it changes
        signal.signal(signal.SIGALRM, self._on_alarm)

    def _on_alarm(self, signum: int, frame: Any) -> None:
        if self.armed:  # an alarm already pending when the call ended is ignored
            self.fired = True
            raise _TimeLimit

    def arm(self, limit_s: float) -> None:
        # process_time: the CPU time RLIMIT_CPU counts, without getrusage's sixteen fields
        cpu = int(time.process_time() + limit_s) + 2  # whole seconds; SIGXCPU ends the process
        hard = self.cpu_hard
        cpu = cpu if hard == resource.RLIM_INFINITY else min(cpu, hard)
        if cpu != self.cpu_soft:
            resource.setrlimit(resource.RLIMIT_CPU, (cpu, hard))
            self.cpu_soft = cpu
        self.fired = False
        self.armed = True
        signal.setitimer(signal.ITIMER_REAL, limit_s, REFIRE_S)

    def disarm(self) -> None:
        self.armed = False
        signal.setitimer(signal.ITIMER_REAL, 0.0)


class _Failure(Exception):
    """A call's verdict: stage, reason, line."""

    def __init__(self, stage: str, reason: str, line: int | None = None) -> None:
        super().__init__(reason)
        self.verdict = {"stage": stage, "reason": reason, "line": line}


def _reward_line(exc: BaseException) -> int | None:
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if f.filename == "<reward>"]
    return frames[-1].lineno if frames else None


def _guarded(timer: _Timer, limit_s: float, fn: Any, *args: Any) -> Any:
    """``fn(*args)`` under the call's limits; every failure becomes a :class:`_Failure`."""
    timer.arm(limit_s)
    try:
        try:
            result = fn(*args)
        finally:
            timer.disarm()
    except _TimeLimit:  # it may have fired inside the 'finally' above, before the timer was disarmed
        timer.disarm()
        raise _Failure("timeout", "the call's timer fired") from None
    except MemoryError as exc:
        raise _Failure("memory", "exceeded its memory limit", _reward_line(exc)) from None
    except RecursionError as exc:
        raise _Failure("runtime", "RecursionError: maximum recursion depth exceeded", _reward_line(exc)) from None
    except RewardRejected as exc:
        raise _Failure(exc.stage, exc.reason, exc.line) from None
    except Exception as exc:  # any error of the reward code is a verdict, not a crash of the worker
        text = str(exc)
        raise _Failure("runtime", f"{type(exc).__name__}: {text[:300] + '...' if len(text) > 300 else text}",
                       _reward_line(exc)) from None
    if timer.fired:  # the code swallowed the timer ('finally: return') and returned late
        raise _Failure("timeout", "the code swallowed the time limit and returned late")
    return result


# ---- the reward ----------------------------------------------------------------------------------------
class _Served:
    """The loaded reward and the record layout the parent last sent: the scalar fields (packed after the call
    header) and the array fields (float64, C order, one after the other) with their per-slot shapes; a step's
    arrays are :attr:`views` of the shared file, mapped read-only."""

    def __init__(self, reward: HybridReward, shared: mmap.mmap) -> None:
        self.reward = reward
        self.shared = shared
        self.scalars: tuple[str, ...] = ()
        self.arrays: tuple[tuple[str, int, int, tuple[int, ...]], ...] = ()
        self.step = _STEP
        self.size = 0
        self.views: dict[str, np.ndarray] = {}

    def set_layout(self, layout: tuple[tuple[str, ...], tuple[tuple[str, tuple[int, ...]], ...]]) -> None:
        scalars, arrays = layout
        self.scalars = tuple(scalars)
        self.step = struct.Struct(_STEP.format + "d" * len(self.scalars))
        spans, start = [], 0
        for name, shape in arrays:
            size = math.prod(shape)
            spans.append((name, start, start + size, tuple(int(d) for d in shape)))
            start += size
        self.arrays = tuple(spans)
        self.size = start
        if 8 * start > len(self.shared):  # the parent checks this; a layout has no answer, so end the protocol
            raise SystemExit("the layout does not fit the shared file")
        flat = np.frombuffer(self.shared, np.float64, start)  # read-only, as the map is
        self.views = {name: flat[lo:hi].reshape(shape) for name, lo, hi, shape in spans}

    def score(self, ctx: RewardContext) -> np.ndarray:
        """total (M,), global terms (G,), local terms (L*M,) of one slot, concatenated in the weights' order."""
        reward = self.reward
        total, g, loc = reward.compute(ctx)
        weights = reward.weights
        return np.concatenate([total, np.array([g[k] for k in weights["global"]]),
                               *(loc[k] for k in weights["local"])])


def _step_fields(served: _Served, payload: bytes) -> tuple[float, dict[str, Any]]:
    """The call's limit and the step's fields: the header's numbers and the arrays the parent wrote."""
    head = served.step
    if len(payload) != head.size:
        raise _Failure("runtime", "the step header does not match the layout sent")
    limit_s, t, n_slots, *scalars = head.unpack(payload)
    fields: dict[str, Any] = dict(served.views)
    fields.update(zip(served.scalars, scalars))
    fields["t"], fields["n_slots"] = t, n_slots
    return limit_s, fields


def _episode_arrays(served: _Served, payload: bytes) -> tuple[float, int, dict[str, np.ndarray]]:
    limit_s, n_slots = _EPISODE.unpack_from(payload)
    offset = _EPISODE.size
    if len(payload) != offset + 8 * n_slots * (2 + len(served.scalars) + served.size):
        raise _Failure("runtime", "the episode does not match the layout sent")
    arrays: dict[str, np.ndarray] = {}
    for name in ("t", "n_slots"):
        arrays[name] = np.frombuffer(payload, np.int64, n_slots, offset)
        offset += 8 * n_slots
    for name in served.scalars:
        arrays[name] = np.frombuffer(payload, np.float64, n_slots, offset)
        offset += 8 * n_slots
    for name, start, stop, shape in served.arrays:
        arrays[name] = np.frombuffer(payload, np.float64, n_slots * (stop - start), offset).reshape((n_slots, *shape))
        offset += 8 * n_slots * (stop - start)
    return limit_s, n_slots, arrays


def _load(timer: _Timer, modules: Mapping[str, Any], request: dict[str, Any], shared: mmap.mmap) -> _Served:
    limit_s = float(request["limit_s"])
    weights = request["weights"]

    def run() -> HybridReward:
        global_fn, local_fn = exec_restricted(request["code"], modules)
        reward = HybridReward(request["name"], request["code"], weights, global_fn, local_fn)
        for i, fields in enumerate(request["records"]):
            for value in fields.values():
                if isinstance(value, np.ndarray):
                    value.setflags(write=False)  # unpickled arrays are writable; the records are not
            try:
                reward.compute(RewardContext(fields))
            except RewardRejected as exc:
                raise RewardRejected("output", f"check record {i}: {exc.reason}") from None
        return reward

    return _Served(_guarded(timer, limit_s, run), shared)


class _Reader:
    """Messages from fd 0, read in as few calls as the pipe allows (a layout and the step after it may come in
    one read)."""

    def __init__(self) -> None:
        self.pending = b""

    def read_exact(self, n: int) -> bytes | None:
        while len(self.pending) < n:
            chunk = os.read(0, max(n - len(self.pending), 1 << 16))
            if not chunk:
                return None
            self.pending += chunk
        data, self.pending = self.pending[:n], self.pending[n:]
        return data


def _send(fd: int, kind: bytes, payload: bytes) -> None:
    view = memoryview(_HEADER.pack(len(payload), kind[0]) + payload)
    while view:
        view = view[os.write(fd, view):]


def serve(out: int, modules: Mapping[str, Any], shared: mmap.mmap) -> None:
    """Answer the parent's requests until it closes the pipe."""
    timer = _Timer()
    reader = _Reader()
    served: _Served | None = None
    while True:
        header = reader.read_exact(_HEADER.size)
        if header is None:
            return
        length, kind = _HEADER.unpack(header)
        payload = reader.read_exact(length)
        if payload is None:
            return
        try:
            if kind == ord("L"):
                served = _load(timer, modules, pickle.loads(payload), shared)  # noqa: S301 - the parent's own request
                _send(out, b"J", json.dumps({"ok": True}).encode())
                continue
            if served is None:
                raise _Failure("runtime", "no reward is loaded")
            if kind == ord("Y"):
                served.set_layout(pickle.loads(payload))  # noqa: S301 - the parent's own request
                continue
            if kind == ord("S"):
                limit_s, fields = _step_fields(served, payload)
                values = _guarded(timer, limit_s, served.score, RewardContext(fields))
            elif kind == ord("P"):
                limit_s, n_slots, arrays = _episode_arrays(served, payload)
                rows = []
                for t in range(n_slots):
                    try:
                        rows.append(_guarded(timer, limit_s, served.score,
                                             RewardContext.from_episode_arrays(arrays, t)))
                    except _Failure as exc:
                        exc.verdict["slot"] = t
                        raise
                values = np.concatenate(rows) if rows else np.empty(0)
            else:
                raise _Failure("runtime", f"unknown request {kind}")
            _send(out, b"F", values.astype(np.float64, copy=False).tobytes())
        except _Failure as exc:
            _send(out, b"E", json.dumps(exc.verdict).encode())


def main() -> None:
    """Entry point: ``memory_mb``, the shared file's descriptor and size on the command line, requests on stdin."""
    memory_mb, shared_fd, shared_size = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    # PROT_READ: neither the record's arrays nor their base can be written from here; the map holds a
    # descriptor of its own (counted in the limit confine() sets), so the inherited one is closed
    shared = mmap.mmap(shared_fd, shared_size, mmap.MAP_SHARED, mmap.PROT_READ)
    os.close(shared_fd)
    np.seterr(all="ignore")  # a reward's overflow is judged on its values, not reported as a warning
    modules = read_only_modules()
    out, held = confine(memory_mb)
    _send(out, b"R", json.dumps(held).encode())
    serve(out, modules, shared)
