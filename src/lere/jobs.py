"""The one job runner of ``lere evolve`` and ``lere reproduce``: content-keyed, cached, resumable, parallel.

A :class:`TrainJob` is plain data (reward code text, the config, seeds, budgets, an output folder and
the trainer as a ``"module:function"`` path), so it pickles into a spawned process or a Ray task. Its
:attr:`~TrainJob.key` hashes everything that decides its result; the trainer returns a JSON-compatible
dict and :func:`run_job` writes it, stamped with the key, to ``<out>/result.json`` atomically. Nobody
parses stdout. :func:`run_jobs` returns the stored result of every job whose ``result.json`` carries
its key (a resumed run redoes nothing finished) and runs the rest on a backend. A worker that dies,
raises or overruns ``job_timeout`` yields a failed result (``status`` "failed" / "timeout"), never a hang.

* ``local``: ``multiprocessing`` with the spawn start method, at most ``workers`` worker processes, each
  kept for job after job, one torch / BLAS thread each.
* ``ray``: Ray tasks (``num_cpus=1``, no automatic retries) on a local Ray or the cluster at
  ``address``; the optional ``[ray]`` extra.

Jobs seed everything from ``TrainJob.seed`` inside the worker, so a job gives the same result on
either backend and with any number of workers.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import importlib
import importlib.util
import json
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

from lere.config import LereConfig, flat_config_dict
from lere.io import atomic_write_json

__all__ = ["TrainJob", "run_job", "run_jobs", "stored_result", "save_result", "keyed_config", "LocalBackend",
           "RayBackend", "BACKENDS", "make_backend", "check_backend", "PLACEMENT_FIELDS"]

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
# Where and how many jobs run at once (``EvolutionConfig``) does not change a job's result, so it is not
# part of the key, and an evolution run may resume on another backend.
PLACEMENT_FIELDS = ("backend", "address", "workers", "job_timeout")
# ``name`` labels, ``out`` locates and ``device`` places a job (a resume may move it to another device).
_UNKEYED = ("name", "out", "device")
_NO_RAY = "backend 'ray' needs Ray, the optional extra: pip install 'lere[ray]' (or use backend 'local')"


def keyed_config(config: LereConfig) -> dict[str, Any]:
    """``config`` as a plain dict without the placement fields: the part that decides a job's result."""
    data = flat_config_dict(config)
    data["evolution"] = {k: v for k, v in data["evolution"].items() if k not in PLACEMENT_FIELDS}
    return data


@dataclass(frozen=True)
class TrainJob:
    """One policy to train and evaluate (picklable; no live objects)."""

    name: str
    """label in logs and results; two jobs differing only in name share their result"""
    trainer: str
    """``module:function`` taking the job and returning its outcome dict, imported in the worker"""
    reward_code: str
    config: LereConfig
    seed: int
    episodes: int
    eval_episodes: int
    eval_seed: int
    out: str
    """folder the trainer owns (checkpoints, evaluation records, result.json)"""
    motion: str = "fm"
    eval_motions: tuple[str, ...] = ()
    """test conditions of ``lere.marl.job:train_and_test`` (``lere.marl.conditions``; empty: ``motion`` alone)"""
    members: tuple[tuple[str, str, str], ...] = ()
    """(name, reward code, out) of every candidate of a shared-collection group job (else empty)"""
    device: str = "cpu"
    """torch device the learner trains on"""

    def __post_init__(self) -> None:
        if self.motion not in ("fm", "im"):
            raise ValueError(f"motion must be 'fm' or 'im', got {self.motion!r}")
        if ":" not in self.trainer:
            raise ValueError(f"trainer must be 'module:function', got {self.trainer!r}")
        for name in ("episodes", "eval_episodes"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

    @property
    def key(self) -> str:
        """Content hash of every field that decides the result (all but ``name``, ``out``, ``device``)."""
        spec = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in _UNKEYED}
        spec["config"] = keyed_config(self.config)
        payload = json.dumps(spec, sort_keys=True, allow_nan=False)
        return hashlib.sha256(payload.encode("utf-8")).hexdigest()[:16]

    @property
    def result_path(self) -> Path:
        return Path(self.out) / "result.json"


def stored_result(job: TrainJob, retry_failed: bool = False) -> dict[str, Any] | None:
    """The result ``job`` left on disk, or None when it must run: none, another job's (its key differs),
    or a failure and ``retry_failed``."""
    if not job.result_path.is_file():
        return None
    result = json.loads(job.result_path.read_text(encoding="utf-8"))
    if result.get("key") != job.key or (retry_failed and result.get("status") != "ok"):
        return None
    return result


def save_result(job: TrainJob, result: Mapping[str, Any]) -> dict[str, Any]:
    """Write ``result`` (stamped with the job's key) to ``result.json`` atomically; returns what was written."""
    stamped = {**result, "key": job.key}
    atomic_write_json(job.result_path, stamped)
    return stamped


def _resolve(path: str) -> Callable[[TrainJob], Mapping[str, Any]]:
    module, _, func = path.partition(":")
    return getattr(importlib.import_module(module), func)


def _failed(job: TrainJob, status: str, error: str, started: float) -> dict[str, Any]:
    return {"name": job.name, "key": job.key, "status": status, "error": error, "wall_s": time.time() - started}


def run_job(job: TrainJob) -> dict[str, Any]:
    """Train one job in this process (one thread) and write ``result.json``; never raises."""
    started = time.time()
    # one thread per job: BLAS, OpenMP (torch reads OMP_NUM_THREADS when it is first imported) and numba;
    # a torch imported before this point (the Ray worker's own) is pinned explicitly
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    try:
        if "torch" in sys.modules:
            sys.modules["torch"].set_num_threads(1)
        outcome = dict(_resolve(job.trainer)(job))
        outcome.setdefault("status", "ok")
        outcome.update(name=job.name, key=job.key, wall_s=time.time() - started)
        json.dumps(outcome, allow_nan=False)  # a trainer bug must surface here, not in the parent
    except Exception as exc:  # a failed job, reported with its traceback
        outcome = _failed(job, "failed", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=8)}", started)
    return save_result(job, outcome)


def _serve(conn: Any) -> None:
    """A worker process: runs the jobs it is sent, one at a time, until it is sent None."""
    from tqdm import tqdm

    # terminate() kills a worker without Python's shutdown, so a multiprocessing lock it made would stay
    # registered with the resource tracker, which then warns of a leak; tqdm makes one for its bars unless
    # given a lock (a thread lock is enough: a worker's bars are its own)
    tqdm.set_lock(threading.RLock())
    while (job := conn.recv()) is not None:
        conn.send(run_job(job))
    conn.close()


OnDone = Callable[[TrainJob, Mapping[str, Any]], None]


def _start_deaf_to_ctrl_c(proc: Any) -> None:
    """Start a worker with SIGINT ignored. Ctrl-C reaches the whole process group; the parent alone
    handles it (and terminates the workers), so a worker prints no traceback of its own. An ignored
    signal stays ignored across exec and Python keeps it so, which covers the worker's start-up imports."""
    if threading.current_thread() is not threading.main_thread():
        proc.start()
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        proc.start()
    finally:
        signal.signal(signal.SIGINT, previous)


def _check(workers: int, job_timeout: float | None) -> None:
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if job_timeout is not None and not job_timeout > 0:
        raise ValueError(f"job_timeout must be > 0 (or None: no limit), got {job_timeout}")


def _overran(started: float, job_timeout: float | None) -> bool:
    return job_timeout is not None and time.time() - started > job_timeout


class _Worker:
    """A spawned worker process, its end of the pipe and the job it runs (index into the run's jobs)."""

    def __init__(self, ctx: Any) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve, args=(child,), name="lere-job-worker", daemon=False)
        _start_deaf_to_ctrl_c(self.proc)
        child.close()
        self.job: int | None = None
        self.started = 0.0

    def give(self, i: int, job: TrainJob) -> None:
        self.job, self.started = i, time.time()
        self.conn.send(job)

    def kill(self) -> None:
        self.proc.terminate()
        self.proc.join(5.0)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


class LocalBackend:
    """Spawned worker processes, at most ``workers``, each running one job at a time; a worker is started once
    and kept for the next job (the imports and compiled kernels are its start-up cost), and killed (a new one
    takes its place) when its job overruns ``job_timeout`` seconds (None: never)."""

    name = "local"

    def __init__(self, workers: int, job_timeout: float | None, poll_s: float = 0.2) -> None:
        _check(workers, job_timeout)
        self.workers = workers
        self.job_timeout = job_timeout
        self.poll_s = poll_s

    def run(self, jobs: Sequence[TrainJob], on_done: OnDone | None = None) -> list[dict[str, Any]]:
        ctx = mp.get_context("spawn")
        results: dict[int, dict[str, Any]] = {}
        pending = list(range(len(jobs)))
        pool: list[_Worker] = []
        try:
            while pending or any(w.job is not None for w in pool):
                idle = [w for w in pool if w.job is None]
                while pending and (idle or len(pool) < self.workers):
                    if not idle:
                        pool.append(_Worker(ctx))
                        idle.append(pool[-1])
                    i = pending.pop(0)
                    idle.pop().give(i, jobs[i])
                busy = [w for w in pool if w.job is not None]
                wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=self.poll_s)
                for worker in busy:
                    i, result = worker.job, self._poll(worker, jobs[worker.job])
                    if result is None:
                        continue
                    if worker.conn.closed:  # it died or was killed: a new one takes the next job
                        pool.remove(worker)
                    worker.job = None
                    if result["status"] != "ok":  # a worker that died or overran wrote nothing itself
                        result = save_result(jobs[i], result)
                    results[i] = result
                    if on_done is not None:
                        on_done(jobs[i], result)
            for worker in pool:
                with contextlib.suppress(OSError):  # one that died while idle has nothing to stop
                    worker.conn.send(None)
            for worker in pool:
                worker.proc.join(5.0)
                worker.kill()  # a worker past its join (stuck at exit) is not waited for
        except BaseException:  # Ctrl-C or a bug in the parent: no worker may outlive it
            for worker in pool:
                worker.proc.terminate()
            for worker in pool:
                worker.kill()
            raise
        return [results[i] for i in range(len(jobs))]

    def _poll(self, worker: _Worker, job: TrainJob) -> dict[str, Any] | None:
        """The finished job's result, a failed one if the worker died or overran (then killed), else None."""
        if worker.conn.poll():
            try:
                return worker.conn.recv()
            except (EOFError, ConnectionResetError):
                pass  # the worker died (a socket pipe may say so by a reset): its exit code below
        if not worker.proc.is_alive():
            worker.proc.join()
            worker.conn.close()
            return _failed(job, "failed", f"worker died with exit code {worker.proc.exitcode}", worker.started)
        if _overran(worker.started, self.job_timeout):
            worker.kill()
            return _failed(job, "timeout", f"exceeded job_timeout={self.job_timeout:g} s", worker.started)
        return None


class RayBackend:
    """Ray tasks (``num_cpus=1``), at most ``workers`` in flight, each cancelled after ``job_timeout`` (None: never)."""

    name = "ray"

    def __init__(self, workers: int, job_timeout: float | None, address: str = "") -> None:
        try:
            import ray
        except ImportError as exc:
            raise ValueError(_NO_RAY) from exc
        _check(workers, job_timeout)
        self._ray = ray
        self.workers = workers
        self.job_timeout = job_timeout
        if not ray.is_initialized():
            if address:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
            else:
                # a local Ray's workers see this process's import path, so a trainer module that is
                # importable here (an uninstalled project, tests) is importable in the tasks too
                path = os.pathsep.join(p for p in sys.path if p and os.path.isdir(p))
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                         runtime_env={"env_vars": {"PYTHONPATH": path}})
        self._task = ray.remote(num_cpus=1, max_retries=0)(run_job)

    def run(self, jobs: Sequence[TrainJob], on_done: OnDone | None = None) -> list[dict[str, Any]]:
        ray = self._ray
        results: dict[int, dict[str, Any]] = {}
        pending = list(enumerate(jobs))
        running: dict[Any, tuple[int, float]] = {}
        try:
            self._loop(jobs, on_done, results, pending, running)
        except BaseException:  # Ctrl-C in the driver: no task may go on training for nobody
            for ref in running:
                ray.cancel(ref, force=True)
            raise
        return [results[i] for i in range(len(jobs))]

    def _loop(self, jobs: Sequence[TrainJob], on_done: OnDone | None, results: dict[int, dict[str, Any]],
              pending: list[tuple[int, TrainJob]], running: dict[Any, tuple[int, float]]) -> None:
        ray = self._ray
        while pending or running:
            while pending and len(running) < self.workers:
                i, job = pending.pop(0)
                running[self._task.remote(job)] = (i, time.time())
            ready, _ = ray.wait(list(running), num_returns=1, timeout=0.5)
            for ref in list(running):
                i, started = running[ref]
                if ref in ready:
                    try:
                        result = ray.get(ref, timeout=60)
                    except Exception as exc:  # a crashed worker or task error: a failed job
                        result = _failed(jobs[i], "failed", f"{type(exc).__name__}: {exc}", started)
                elif _overran(started, self.job_timeout):
                    ray.cancel(ref, force=True)
                    result = _failed(jobs[i], "timeout", f"exceeded job_timeout={self.job_timeout:g} s", started)
                else:
                    continue
                del running[ref]
                if result["status"] != "ok":  # written here too: a task on another node wrote on its disk
                    result = save_result(jobs[i], result)
                results[i] = result
                if on_done is not None:
                    on_done(jobs[i], result)


BACKENDS: dict[str, Callable[..., Any]] = {"local": LocalBackend, "ray": RayBackend}


def check_backend(name: str) -> None:
    """Raise ValueError for an unknown backend or a missing Ray, before a run starts on work that would need it."""
    if name not in BACKENDS:
        raise ValueError(f"backend {name!r} is unknown; valid: {sorted(BACKENDS)}")
    if name == "ray" and importlib.util.find_spec("ray") is None:
        raise ValueError(_NO_RAY)


def make_backend(name: str, workers: int, job_timeout: float | None, address: str = "") -> Any:
    """The backend called ``name`` ("local" or "ray")."""
    if name == "local":
        return LocalBackend(workers, job_timeout)
    check_backend(name)
    return RayBackend(workers, job_timeout, address)


def run_jobs(jobs: Sequence[TrainJob], backend: str = "local", workers: int = 1, job_timeout: float | None = None,
             address: str = "", on_done: OnDone | None = None, retry_failed: bool = False,
             on_todo: Callable[[int], None] | None = None) -> list[dict[str, Any]]:
    """The result of every job, in order: stored ones as they are, the others run on ``backend``.

    Jobs with one ``out`` run once (the reproduction's experiments ask for some jobs several times).
    ``on_todo`` is told how many jobs will run, before any does (a progress bar's total); ``on_done`` sees each
    job that ran as it finishes. A stored failure is final unless ``retry_failed``.
    """
    by_out: dict[str, TrainJob] = {}
    for job in jobs:
        other = by_out.setdefault(job.out, job)
        if other.key != job.key:
            raise ValueError(f"jobs {other.name!r} and {job.name!r} differ but share the folder {job.out!r}")
    results = {out: stored_result(job, retry_failed) for out, job in by_out.items()}
    todo = [job for out, job in by_out.items() if results[out] is None]
    if on_todo is not None:
        on_todo(len(todo))
    if todo:
        ran = make_backend(backend, workers, job_timeout, address).run(todo, on_done)
        results.update((job.out, result) for job, result in zip(todo, ran))
    return [results[job.out] for job in jobs]
