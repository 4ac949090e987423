"""Training with ``MaddpgConfig.num_envs`` episodes stepped together: each sub-episode is the lone episode of its
own seed, the update schedule counts every transition, exact resume, and batched acting equals per-episode acting."""

import dataclasses
import json

import numpy as np
import pytest

from lere.config import ConfigError, LereConfig, MaddpgConfig
from lere.env import UavCellFreeEnv
from lere.evolution.relabel import GROUP_TRAINER, train_group
from lere.jobs import TrainJob
from lere.marl import apply_preset, train
from lere.marl.rollout import episode_seed
from lere.marl.rundir import load_checkpoint
from lere.rewards import NAMED_REWARDS


def smoke_config(**maddpg):
    cfg = apply_preset(LereConfig(), "smoke")
    mc = dataclasses.replace(cfg.maddpg, **{"eval_every": 2, "checkpoint_every": 2, **maddpg})
    return dataclasses.replace(cfg, maddpg=mc)


class Killed(Exception):
    pass


@pytest.fixture(scope="module")
def vec_run(tmp_path_factory):
    """5 episodes in groups of 3 (episodes 1-3, then 4-5), the whole buffer kept."""
    out = tmp_path_factory.mktemp("vec") / "run"
    return train(smoke_config(num_envs=3), "lere_opt", motion="fm", episodes=5, seed=4, out=out, progress=False)


def test_each_parallel_episode_is_the_lone_episode_of_its_seed(vec_run):
    """Replaying a sub-episode's stored actions in a lone env reset with its episode seed gives its stored
    observations: the group stepped every episode on its own seed and its own random streams."""
    cfg = vec_run.config
    data = load_checkpoint(vec_run.run_dir / "checkpoint.pt")["buffer"]["data"]
    obs, actions, next_obs = (data[k].numpy() for k in ("obs", "actions", "next_obs"))
    t_len = cfg.scenario.episode_length
    assert obs.shape[0] == 5 * t_len
    groups = [(0, 3), (3, 2)]          # (first episode, size); a group's slot t holds its E transitions in order
    for first, size in groups:
        base = first * t_len
        for e in range(size):
            env = UavCellFreeEnv(cfg.scenario, motion="fm")
            o = env.reset_arrays(seed=episode_seed(4, first + e))
            for t in range(t_len):
                i = base + t * size + e
                np.testing.assert_allclose(obs[i], o, atol=1e-6)
                o, _, _, _ = env.step_arrays(actions[i])
                np.testing.assert_allclose(next_obs[i], o, atol=1e-6)


def test_history_evaluations_and_update_count(vec_run):
    cfg, t_len = vec_run.config.maddpg, vec_run.config.scenario.episode_length
    assert [r["episode"] for r in vec_run.history] == [1, 2, 3, 4, 5]
    # evaluations after the groups that pass a multiple of eval_every (2 and 4) and after the last
    assert [e["episode"] for e in vec_run.evaluations] == [3, 5]
    # the schedule counts transitions: step s (1-based over the run) is followed by an update when it is
    # past the warm-up, a batch is stored (s transitions) and s is a multiple of update_every
    due = [s for s in range(1, 5 * t_len + 1)
           if s >= cfg.warmup_steps and s >= cfg.batch_size and s % cfg.update_every == 0]
    assert vec_run.agent.updates == len(due) * cfg.updates_per_round
    assert vec_run.env_steps == 5 * t_len
    meta = json.loads((vec_run.run_dir / "run.json").read_text())
    assert meta["status"] == "complete" and meta["episodes_done"] == 5


def test_resume_of_a_parallel_run_equals_the_uninterrupted_one(tmp_path):
    cfg = smoke_config(num_envs=2)
    reference = train(cfg, "lere_opt", motion="im", episodes=6, seed=1, out=tmp_path / "ref", progress=False)

    def kill_in_second_group(row):
        if row["episode"] == 4:
            raise Killed()

    out = tmp_path / "run"
    with pytest.raises(Killed):
        train(cfg, "lere_opt", motion="im", episodes=6, seed=1, out=out, progress=False,
              callback=kill_in_second_group)
    assert json.loads((out / "run.json").read_text())["episodes_done"] == 2
    resumed = train(None, motion="im", seed=1, out=out, resume=True, progress=False)
    assert [r["S_ep"] for r in resumed.history] == [r["S_ep"] for r in reference.history]
    assert [r["critic_loss"] for r in resumed.history] == [r["critic_loss"] for r in reference.history]
    assert resumed.evaluations == reference.evaluations


def test_bad_num_envs_and_relabelled_groups():
    with pytest.raises(ConfigError, match="num_envs"):
        MaddpgConfig(num_envs=0)
    cfg = smoke_config(num_envs=2)
    job = TrainJob(name="g", trainer=GROUP_TRAINER, reward_code=NAMED_REWARDS["lere_opt"], config=cfg, seed=0,
                   episodes=1, eval_episodes=1, eval_seed=0, out="unused", motion="im",
                   members=(("a", NAMED_REWARDS["lere_opt"], "unused"), ("b", NAMED_REWARDS["human"], "unused")))
    with pytest.raises(ValueError, match="num_envs = 2"):
        train_group(job)


def test_cli_num_envs(tmp_path, capsys):
    from lere.cli import main
    from lere.config import load_config

    out = tmp_path / "cli"
    assert main(["train", "--preset", "smoke", "--episodes", "2", "--num-envs", "2", "--motion", "im",
                 "--out", str(out), "--no-progress"]) == 0
    assert load_config(out / "config.toml").maddpg.num_envs == 2
    assert json.loads((out / "run.json").read_text())["episodes_done"] == 2
    capsys.readouterr()
    assert main(["train", "--resume", str(out), "--num-envs", "4", "--no-progress"]) == 2
    assert "--num-envs" in capsys.readouterr().err
    assert main(["train", "--preset", "smoke", "--num-envs", "0", "--out", str(tmp_path / "b"),
                 "--no-progress"]) == 2
    assert "--num-envs must be >= 1" in capsys.readouterr().err
