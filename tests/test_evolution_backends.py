"""Training backends: structured results, failures as failed candidates (raise, die, hang), one thread
per job, results on disk, and the same results on the local and Ray backends."""

from __future__ import annotations

import json
import os
import time

import pytest

from lere.config import LereConfig
from lere.evolution.backends import LocalBackend, TrainJob, make_backend, run_job

HERE = __name__  # spawned workers import this module by name (pytest puts tests/ on sys.path)


def torch_trainer(job):
    """A tiny seeded regression: the result depends on every RNG the seed controls."""
    import numpy as np
    import torch

    torch.manual_seed(job.seed)
    rng = np.random.default_rng(job.seed)
    x = torch.as_tensor(rng.normal(size=(64, 3)), dtype=torch.float32)
    y = x @ torch.tensor([1.0, -2.0, 0.5]) + 0.1 * torch.randn(64)
    net = torch.nn.Linear(3, 1)
    opt = torch.optim.SGD(net.parameters(), lr=0.1)
    for _ in range(20):
        opt.zero_grad()
        loss = ((net(x).squeeze(-1) - y) ** 2).mean()
        loss.backward()
        opt.step()
    return {"loss": float(loss.detach()), "threads": torch.get_num_threads(), "omp": os.environ["OMP_NUM_THREADS"],
            "pid": os.getpid()}


def raising_trainer(job):
    raise RuntimeError(f"boom in {job.name}")


def dying_trainer(job):
    os._exit(7)


def sleeping_trainer(job):
    time.sleep(120)
    return {}


def bad_output_trainer(job):
    return {"value": float("nan")}


def job(tmp_path, name, trainer="torch_trainer", seed=0):
    return TrainJob(name=name, reward_code="", config=LereConfig(), seed=seed, out=str(tmp_path / name),
                    episodes=1, eval_episodes=1, eval_seed=0, trainer=f"{HERE}:{trainer}")


def test_local_backend_results_failures_and_timeouts(tmp_path):
    jobs = [job(tmp_path, "a", seed=1), job(tmp_path, "raise", "raising_trainer"),
            job(tmp_path, "die", "dying_trainer"), job(tmp_path, "nan", "bad_output_trainer"),
            job(tmp_path, "b", seed=2)]
    seen = []
    results = LocalBackend(workers=2, job_timeout=120.0).run(jobs, on_done=lambda j, r: seen.append(j.name))
    assert sorted(seen) == sorted(j.name for j in jobs)
    by = {r["name"]: r for r in results}
    assert [r["name"] for r in results] == [j.name for j in jobs]
    assert by["a"]["status"] == by["b"]["status"] == "ok"
    assert by["a"]["threads"] == 1 and by["a"]["omp"] == "1" and by["a"]["pid"] != os.getpid()
    assert by["a"]["loss"] != by["b"]["loss"]
    assert by["raise"]["status"] == "failed" and "boom in raise" in by["raise"]["error"]
    assert by["die"]["status"] == "failed" and "exit code 7" in by["die"]["error"]
    assert by["nan"]["status"] == "failed" and "ValueError" in by["nan"]["error"]
    for j in jobs:  # every verdict is on disk, so a resumed run does not redo it
        assert json.loads(j.result_path.read_text())["status"] == by[j.name]["status"]


def test_a_hanging_job_times_out_and_is_written(tmp_path):
    (result,) = LocalBackend(workers=1, job_timeout=1.0).run([job(tmp_path, "hang", "sleeping_trainer")])
    assert result["status"] == "timeout" and "job_timeout=1" in result["error"]
    assert json.loads((tmp_path / "hang" / "result.json").read_text())["status"] == "timeout"


def test_same_job_same_result_in_process_and_in_a_worker(tmp_path, monkeypatch):
    import torch

    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        monkeypatch.setenv(var, os.environ.get(var, ""))  # run_job pins them to 1; restored afterwards
    threads = torch.get_num_threads()
    try:
        inline = run_job(job(tmp_path, "x", seed=5))
    finally:
        torch.set_num_threads(threads)
    (worker,) = LocalBackend(workers=1, job_timeout=60.0).run([job(tmp_path / "w", "x", seed=5)])
    assert inline["loss"] == worker["loss"]


def test_backend_argument_errors():
    with pytest.raises(ValueError, match="unknown"):
        make_backend("slurm", 1, 10.0)
    with pytest.raises(ValueError, match="workers"):
        LocalBackend(0, 10.0)
    with pytest.raises(ValueError, match="trainer"):
        TrainJob(name="x", reward_code="", config=LereConfig(), seed=0, out="x", episodes=1, eval_episodes=1,
                 eval_seed=0, trainer="no_colon")


@pytest.mark.slow  # starting Ray takes ~15 s; run with -m slow (skipped without the [ray] extra)
def test_ray_backend_matches_local(tmp_path):
    pytest.importorskip("ray")
    from lere.evolution.backends import RayBackend

    jobs = [job(tmp_path / "ray", f"j{s}", seed=s) for s in range(3)] + [job(tmp_path / "ray", "die", "dying_trainer")]
    ray_results = RayBackend(workers=2, job_timeout=60.0).run(jobs)
    local = LocalBackend(workers=2, job_timeout=60.0).run(
        [job(tmp_path / "local", f"j{s}", seed=s) for s in range(3)])
    assert [r["loss"] for r in ray_results[:3]] == [r["loss"] for r in local]
    assert ray_results[3]["status"] == "failed"
