"""The job runner (lere.jobs): content keys, resume from stored results, failures as failed results
(raise, die, hang), one thread per job, and the same results with 1 or 2 workers and on Ray."""

from __future__ import annotations

import dataclasses
import json
import os
import time

import pytest

from lere.config import LereConfig
from lere.jobs import LocalBackend, TrainJob, check_backend, make_backend, run_job, run_jobs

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


def numpy_trainer(job):
    """A seeded draw: cheap to start (no torch), so the runner tests stay fast."""
    import numpy as np

    return {"value": float(np.random.default_rng(job.seed).normal()), "pid": os.getpid()}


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
    return TrainJob(name=name, trainer=f"{HERE}:{trainer}", reward_code="", config=LereConfig(), seed=seed,
                    episodes=1, eval_episodes=1, eval_seed=0, out=str(tmp_path / name))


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
    assert by["raise"]["status"] == "failed" and "RuntimeError: boom in raise" in by["raise"]["error"]
    assert "raising_trainer" in by["raise"]["error"]  # the traceback says where
    assert by["die"]["status"] == "failed" and "exit code 7" in by["die"]["error"]
    assert by["nan"]["status"] == "failed" and "ValueError" in by["nan"]["error"]
    for j in jobs:  # every verdict is on disk with its key, so a resumed run does not redo it
        stored = json.loads(j.result_path.read_text())
        assert stored["status"] == by[j.name]["status"] and stored["key"] == j.key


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


def test_two_workers_give_the_results_of_one(tmp_path):
    one = run_jobs([job(tmp_path / "one", f"j{s}", "numpy_trainer", seed=s) for s in (1, 2, 3)], "local", workers=1)
    two = run_jobs([job(tmp_path / "two", f"j{s}", "numpy_trainer", seed=s) for s in (1, 2, 3)], "local", workers=2)
    assert [r["value"] for r in one] == [r["value"] for r in two] and len({r["value"] for r in one}) == 3
    assert len({r["pid"] for r in one}) == 1 and len({r["pid"] for r in two}) <= 2  # workers are kept
    assert [r["key"] for r in one] == [r["key"] for r in two]  # the folder is no part of the key


def test_the_key_is_the_content_of_the_spec():
    base = TrainJob(name="a", trainer="m:f", reward_code="R", config=LereConfig(), seed=0, episodes=2,
                    eval_episodes=1, eval_seed=7, out="x")
    assert base.key == dataclasses.replace(base).key
    assert len(base.key) == 16 and int(base.key, 16) >= 0
    cfg = LereConfig()
    changed = {"trainer": "m:g", "reward_code": "R2", "seed": 1, "episodes": 3, "eval_episodes": 2, "eval_seed": 8,
               "motion": "im", "eval_motions": ("fm",), "members": (("c", "R", "y"),),
               "config": dataclasses.replace(cfg, maddpg=dataclasses.replace(cfg.maddpg, batch_size=128))}
    unkeyed = {"name", "out", "device"}
    assert set(changed) | unkeyed == {f.name for f in dataclasses.fields(TrainJob)}  # every field is covered
    keys = {field: dataclasses.replace(base, **{field: value}).key for field, value in changed.items()}
    assert base.key not in keys.values() and len(set(keys.values())) == len(keys)
    # what labels, locates or places a job, and where the evolution runs it, decide no result
    placement = dataclasses.replace(cfg.evolution, backend="ray", address="h:1", workers=9, job_timeout=5.0)
    same = [dataclasses.replace(base, name="b", out="z", device="cuda"),
            dataclasses.replace(base, config=dataclasses.replace(cfg, evolution=placement))]
    assert {j.key for j in same} == {base.key}


def test_a_resumed_run_skips_finished_jobs(tmp_path):
    jobs = [job(tmp_path, f"j{s}", "numpy_trainer", seed=s) for s in (1, 2)]
    first = run_jobs(jobs, "local", workers=2)
    ran = []
    again = run_jobs(jobs + [jobs[0]], "local", workers=2, on_done=lambda j, r: ran.append(j.name))
    assert ran == [] and again == first + first[:1]  # nothing ran; a job asked for twice is one job
    # a result.json another spec left there is stale: that job runs again
    stale = dataclasses.replace(jobs[1], seed=3)
    (rerun,) = run_jobs([stale], "local", on_done=lambda j, r: ran.append(j.name))
    assert ran == ["j2"] and rerun["key"] == stale.key and rerun["value"] != first[1]["value"]
    with pytest.raises(ValueError, match="share the folder"):
        run_jobs([jobs[0], dataclasses.replace(jobs[0], seed=9)])


def test_a_failed_job_is_kept_unless_retried(tmp_path):
    failing = job(tmp_path, "raise", "raising_trainer")
    (failed,) = run_jobs([failing])
    assert failed["status"] == "failed" and "boom in raise" in failed["error"]
    ran = []
    assert run_jobs([failing], on_done=lambda j, r: ran.append(j.name)) == [failed] and ran == []
    run_jobs([failing], retry_failed=True, on_done=lambda j, r: ran.append(j.name))
    assert ran == ["raise"]


def test_the_reproduction_names_its_failed_jobs(tmp_path):
    from lere.experiments.core import ReproContext
    from lere.experiments.presets import get_preset

    ctx = ReproContext(preset=get_preset("smoke"), base=LereConfig(), out=tmp_path, progress=False)
    good = ctx.job("ok", "lere_opt", "fm", seed=0)
    assert good.out == str(tmp_path / "runs" / good.key)
    bad = dataclasses.replace(ctx.job("LERE-FM", "lere_opt", "fm", seed=1), trainer=f"{HERE}:raising_trainer")
    with pytest.raises(RuntimeError, match=r"1 training job\(s\) failed(.|\n)*LERE-FM .*boom in LERE-FM"):
        ctx.run_jobs([bad])


def test_backend_argument_errors(monkeypatch):
    with pytest.raises(ValueError, match="unknown"):
        make_backend("slurm", 1, 10.0)
    with pytest.raises(ValueError, match="workers"):
        LocalBackend(0, 10.0)
    with pytest.raises(ValueError, match="job_timeout"):
        LocalBackend(1, 0.0)
    with pytest.raises(ValueError, match="trainer"):
        TrainJob(name="x", trainer="no_colon", reward_code="", config=LereConfig(), seed=0, episodes=1,
                 eval_episodes=1, eval_seed=0, out="x")
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    with pytest.raises(ValueError, match=r"pip install 'lere\[ray\]'"):
        check_backend("ray")


def test_reproduce_on_ray_without_ray_names_the_extra(tmp_path, monkeypatch, capsys):
    import importlib.util

    from lere.cli import main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    out = tmp_path / "r"
    assert main(["reproduce", "--preset", "smoke", "--backend", "ray", "--out", str(out), "--no-progress"]) == 2
    assert "pip install 'lere[ray]'" in capsys.readouterr().err and not out.exists()  # before any work


@pytest.mark.slow  # starting Ray takes ~15 s and the jobs train for real; run with -m slow
def test_ray_gives_the_numbers_of_local(tmp_path):
    ray = pytest.importorskip("ray", reason="the [ray] extra is not installed: pip install 'lere[ray]'")
    from lere.experiments.core import ReproContext
    from lere.experiments.presets import get_preset

    def smoke_jobs(root):
        ctx = ReproContext(preset=get_preset("smoke"), base=LereConfig(), out=root, progress=False)
        return [ctx.job(f"s{s}", "lere_opt", "fm", seed=s) for s in (0, 1)]

    path = os.pathsep.join(p for p in __import__("sys").path if p and os.path.isdir(p))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": {"PYTHONPATH": path}})
    try:
        on_ray = run_jobs(smoke_jobs(tmp_path / "ray") + [job(tmp_path / "ray", "die", "dying_trainer")], "ray",
                          workers=2)
    finally:
        ray.shutdown()
    local = run_jobs(smoke_jobs(tmp_path / "local"), "local", workers=2)
    assert [r["status"] for r in on_ray] == ["ok", "ok", "failed"], on_ray[0].get("error")
    def learning(result):  # the history without its timings
        return [{k: v for k, v in row.items() if k != "steps_per_s"} for row in result["history"]]

    for a, b in zip(on_ray, local):
        assert a["key"] == b["key"] and a["tests"] == b["tests"] and learning(a) == learning(b)
    assert local[0]["tests"] != local[1]["tests"]  # the seeds matter, so equality above means something
