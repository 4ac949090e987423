"""Shared collection with relabelling: a group of one reproduces independent MADDPG training exactly,
a group of K steps the environment once per slot, and the loop runs with it switched on."""

from __future__ import annotations

import dataclasses

import pytest

from lere.config import LereConfig
from lere.evolution.offline import PLANNER_GENOMES, render_reward
from lere.evolution.presets import apply_evolve_preset
from lere.evolution.relabel import GROUP_TRAINER
from lere.jobs import TrainJob, run_job
from lere.marl.job import TRAINER


def smoke(episodes=3):
    cfg = apply_evolve_preset(LereConfig(), "smoke")
    return dataclasses.replace(cfg, evolution=dataclasses.replace(cfg.evolution, train_episodes=episodes))


def job(cfg, out, name="g", members=(), **kw):
    return TrainJob(name=name, trainer=kw.pop("trainer", TRAINER), reward_code=kw.pop("code", ""), config=cfg,
                    seed=0, out=str(out), episodes=3, eval_episodes=1, eval_seed=cfg.maddpg.eval_seed, motion="fm",
                    members=tuple(members), **kw)


@pytest.fixture
def one_thread(monkeypatch):
    import os

    import torch

    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        monkeypatch.setenv(var, os.environ.get(var, ""))
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


def test_group_of_one_equals_independent_maddpg_training(tmp_path, one_thread):
    cfg = smoke()
    code = render_reward(PLANNER_GENOMES[1])
    independent = run_job(job(cfg, tmp_path / "ind", name="a", code=code))  # lere.marl.train
    group = run_job(job(cfg, tmp_path / "grp", trainer=GROUP_TRAINER, members=[("a", code, str(tmp_path / "grp/a"))]))
    assert independent["status"] == group["status"] == "ok", (independent.get("error"), group.get("error"))
    member = group["members"][0]
    # one schema: the member's outcome is the independent job's, but for where its policy is and who it shared with
    where = ("name", "key", "wall_s", "policy_dir", "policy_file", "shared_with")

    def untimed(outcome):
        kept = {k: v for k, v in outcome.items() if k not in where}
        return {**kept, "history": [{k: v for k, v in row.items() if k != "steps_per_s"} for row in kept["history"]]}

    assert untimed(member) == untimed(independent), "the member and the independent job differ"
    assert member["tests"]["fm"]["S_ep"] and member["evaluations"] and member["updates"] > 0


def test_group_steps_the_environment_once_for_all_members(tmp_path, one_thread):
    cfg = smoke()
    codes = [render_reward(g) for g in PLANNER_GENOMES]
    members = [(f"c{k}", c, str(tmp_path / f"c{k}")) for k, c in enumerate(codes)]
    out = run_job(job(cfg, tmp_path, trainer=GROUP_TRAINER, members=members))
    assert out["status"] == "ok", out.get("error")
    assert out["env_steps"] == 3 * cfg.scenario.episode_length  # not 3 x that
    names = [m["name"] for m in out["members"]]
    assert names == ["c0", "c1", "c2"]
    # episode e is collected by learner e mod K; every learner logs it under its own reward
    assert [h["collector"] for h in out["members"][0]["history"]] == ["c0", "c1", "c2"]
    assert all((tmp_path / f"c{k}" / "policy.pt").is_file() for k in range(3))


@pytest.mark.slow
def test_loop_with_relabel(tmp_path):
    from lere.evolution import run_lere

    cfg = smoke(2)
    cfg = dataclasses.replace(cfg, evolution=dataclasses.replace(cfg.evolution, relabel=True))
    res = run_lere(cfg, tmp_path / "run", progress=False)
    assert res.accounting["trained"] == 4 and (res.out / "rounds" / "r0" / "shared" / "result.json").is_file()
    assert (res.best_policy_dir / "policy.pt").is_file()
