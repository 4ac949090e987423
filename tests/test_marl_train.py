"""Training runs on the real environment (smoke budgets): history, run directory, determinism, exact
resume after a kill at any point, bad input, evaluation on fixed seeds, and the CLI."""

import dataclasses
import json
import shutil

import numpy as np
import pytest
import torch

from lere.baselines import make_policy
from lere.cli import main
from lere.config import LereConfig, load_config
from lere.env import ENV_VERSION
from lere.marl import TRAIN_PRESETS, apply_preset, evaluate, load_run, train
from lere.rewards import NAMED_REWARDS, get_reward


def smoke_config(**maddpg):
    cfg = apply_preset(LereConfig(), "smoke")
    # evaluate every episode on one test seed with few draws: cheap, but the periodic branch runs.
    mc = dataclasses.replace(cfg.maddpg, **{"eval_every": 2, "checkpoint_every": 2, **maddpg})
    return dataclasses.replace(cfg, maddpg=mc)


def actor_params(agent):
    return [p.detach().clone() for p in agent.actor.parameters()]


class Killed(Exception):
    """Stands in for a kill: raised from inside the run."""


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    """An uninterrupted 5-episode run with checkpoints every 2 episodes."""
    out = tmp_path_factory.mktemp("runs") / "ref"
    return train(smoke_config(), "lere_opt", motion="fm", episodes=5, seed=3, out=out, progress=False)


def test_history_rows_hold_metrics_components_and_losses(reference_run):
    h = reference_run.history
    assert [r["episode"] for r in h] == [1, 2, 3, 4, 5]
    weights = get_reward("lere_opt").weights
    for row in h:
        assert np.isfinite(row["S_ep"]) and row["S_ep"] > 0 and 0 <= row["PER_ep"]
        assert row["steps_per_s"] > 0
        for kind in ("global", "local"):
            for name in weights[kind]:
                assert f"{kind}/{name}/mean" in row and row[f"{kind}/{name}/var"] >= 0
    # the update branch ran (smoke: 10 warm-up steps, 10 slots per episode)
    assert h[-1]["updates"] > 0 and np.isfinite(h[-1]["critic_loss"]) and h[0]["critic_loss"] is None
    # global terms are the same for every agent: zero variance across agents
    assert all(row[f"global/{n}/var"] == 0.0 for row in h for n in weights["global"])
    assert [e["episode"] for e in reference_run.evaluations] == [2, 4, 5]
    assert reference_run.final_eval is not None and len(reference_run.final_eval.records) == 1


def test_history_return_matches_the_reward_rescoring_the_episode():
    """The logged return is G = 1/M sum_m sum_t r_m: re-score a kept evaluation episode independently."""
    cfg = smoke_config()
    reward = get_reward("lere_opt")
    res = evaluate(make_policy("hover"), cfg.scenario, motion="im", episodes=1, seed=5, keep_records=True,
                   reward=reward, realizations=8)
    rec = res.records[0]
    total = sum(reward.evaluate(step).total.sum() for step in rec.steps()) / cfg.scenario.n_uavs
    assert res.returns[0] == pytest.approx(total, rel=1e-12)


def test_run_directory_contents(reference_run):
    d = reference_run.run_dir
    for name in ("run.json", "config.toml", "reward.py", "metrics.csv", "metrics.jsonl", "evaluations.jsonl",
                 "checkpoint.pt", "learning_curve.png", "final_eval/seed_10000.npz"):
        assert (d / name).is_file(), name
    assert load_config(d / "config.toml") == reference_run.config
    meta = json.loads((d / "run.json").read_text())
    assert meta["status"] == "complete" and meta["episodes_done"] == 5 and meta["motion"] == "fm"
    assert (d / "reward.py").read_text() == NAMED_REWARDS["lere_opt"]
    lines = (d / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(x)["S_ep"] for x in lines] == [r["S_ep"] for r in reference_run.history]
    assert len((d / "metrics.csv").read_text().splitlines()) == 6
    cfg, agent, meta = load_run(d)
    obs = np.random.default_rng(0).normal(size=(agent.n_agents, agent.obs_dim))
    np.testing.assert_array_equal(agent.act(obs), reference_run.agent.act(obs))


def test_same_seed_same_run_in_memory():
    a = train(smoke_config(), "lere_opt", motion="im", episodes=3, seed=1, progress=False)
    b = train(smoke_config(), "lere_opt", motion="im", episodes=3, seed=1, progress=False)
    c = train(smoke_config(), "lere_opt", motion="im", episodes=3, seed=2, progress=False)
    assert a.run_dir is None
    strip = [{k: v for k, v in r.items() if k != "steps_per_s"} for r in a.history]
    assert strip == [{k: v for k, v in r.items() if k != "steps_per_s"} for r in b.history]
    for p, q in zip(actor_params(a.agent), actor_params(b.agent)):
        assert torch.equal(p, q)
    assert a.history[0]["S_ep"] != c.history[0]["S_ep"]


def _same_result(run, reference):
    assert [r["S_ep"] for r in run.history] == [r["S_ep"] for r in reference.history]
    assert [r["critic_loss"] for r in run.history] == [r["critic_loss"] for r in reference.history]
    assert run.evaluations == reference.evaluations
    for p, q in zip(actor_params(run.agent), actor_params(reference.agent)):
        assert torch.equal(p, q)


def test_resume_after_kill_between_episodes_equals_uninterrupted(tmp_path, reference_run):
    out = tmp_path / "run"

    def kill_after_3(row):
        if row["episode"] == 3:
            raise Killed()

    with pytest.raises(Killed):
        train(smoke_config(), "lere_opt", motion="fm", episodes=5, seed=3, out=out, progress=False,
              callback=kill_after_3)
    assert json.loads((out / "run.json").read_text())["episodes_done"] == 2   # last checkpoint
    resumed = train(None, motion="fm", seed=3, out=out, resume=True, progress=False)
    _same_result(resumed, reference_run)
    def rows(d):
        return [{k: v for k, v in json.loads(x).items() if k != "steps_per_s"}
                for x in (d / "metrics.jsonl").read_text().splitlines()]

    assert rows(out) == rows(reference_run.run_dir)


def test_resume_after_kill_mid_episode_equals_uninterrupted(tmp_path, reference_run, faulty_reward):
    out = tmp_path / "run"
    with pytest.raises(Killed):   # 10 slots per episode: dies in the 4th episode
        train(smoke_config(), faulty_reward(35, Killed), motion="fm", episodes=5, seed=3, out=out, progress=False)
    resumed = train(None, "lere_opt", motion="fm", seed=3, out=out, resume=True, progress=False)
    _same_result(resumed, reference_run)


def test_resume_before_first_checkpoint_and_extension(tmp_path, faulty_reward):
    out = tmp_path / "run"
    with pytest.raises(Killed):   # killed in episode 1, before any checkpoint
        train(smoke_config(), faulty_reward(4, Killed), motion="im", episodes=2, seed=0, out=out, progress=False)
    first = train(None, motion="im", seed=0, out=out, resume=True, progress=False)
    assert len(first.history) == 2
    longer = train(None, motion="im", seed=0, out=out, resume=True, episodes=4, progress=False)
    assert [r["episode"] for r in longer.history] == [1, 2, 3, 4]
    assert longer.history[:2] == first.history


def test_never_overwrites_without_force(tmp_path):
    out = tmp_path / "run"
    train(smoke_config(), "lere_opt", motion="im", episodes=1, seed=0, out=out, progress=False)
    before = (out / "metrics.jsonl").read_text()
    with pytest.raises(FileExistsError, match="force"):
        train(smoke_config(), "human", motion="im", episodes=1, seed=1, out=out, progress=False)
    assert (out / "metrics.jsonl").read_text() == before
    train(smoke_config(), "human", motion="im", episodes=1, seed=1, out=out, force=True, progress=False)
    assert json.loads((out / "run.json").read_text())["reward"] == "human"
    other = tmp_path / "notarun"
    other.mkdir()
    (other / "precious.txt").write_text("keep")
    with pytest.raises(FileExistsError, match="not a LERE run"):
        train(smoke_config(), "human", motion="im", episodes=1, out=other, force=True, progress=False)
    assert (other / "precious.txt").read_text() == "keep"


def test_bad_input_errors(tmp_path, reference_run):
    cfg = smoke_config()
    with pytest.raises(ValueError, match="unknown reward 'nope'"):
        train(cfg, "nope", episodes=1, progress=False)
    with pytest.raises(ValueError, match="motion"):
        train(cfg, "lere_opt", motion="xm", episodes=1, progress=False)
    with pytest.raises(ValueError, match="episodes"):
        train(cfg, "lere_opt", episodes=0, progress=False)
    with pytest.raises(ValueError, match="resume=True needs out"):
        train(cfg, "lere_opt", resume=True, progress=False)
    with pytest.raises(ValueError, match="no CUDA"):
        if torch.cuda.is_available():
            raise ValueError("no CUDA (skipped: a GPU is present)")
        train(cfg, "lere_opt", episodes=1, device="cuda", progress=False)
    # config from another M/K/N on resume
    other = dataclasses.replace(cfg, scenario=dataclasses.replace(
        cfg.scenario, radio=dataclasses.replace(cfg.scenario.radio, n_antennas=8)))
    with pytest.raises(ValueError, match="n_antennas"):
        train(other, motion="fm", seed=3, out=reference_run.run_dir, resume=True, progress=False)
    with pytest.raises(ValueError, match="seed"):
        train(None, motion="fm", seed=4, out=reference_run.run_dir, resume=True, progress=False)
    # a corrupted checkpoint
    bad = tmp_path / "bad"
    train(cfg, "lere_opt", motion="im", episodes=1, seed=0, out=bad, progress=False)
    raw = (bad / "checkpoint.pt").read_bytes()
    (bad / "checkpoint.pt").write_bytes(raw[: len(raw) // 3])
    with pytest.raises(ValueError, match="corrupted"):
        load_run(bad)
    with pytest.raises(ValueError, match="corrupted"):
        train(None, motion="im", seed=0, out=bad, resume=True, progress=False)
    # a config.toml that no longer matches the checkpoint's M/K
    cfg_k = dataclasses.replace(cfg, scenario=dataclasses.replace(cfg.scenario, n_ues=8))
    good = tmp_path / "good"
    train(cfg, "lere_opt", motion="im", episodes=1, seed=0, out=good, progress=False)
    from lere.config import save_config

    save_config(cfg_k, good / "config.toml")
    with pytest.raises(ValueError, match="trained for"):
        load_run(good)


def test_reward_code_text_and_object_train():
    code = NAMED_REWARDS["human"]
    res = train(smoke_config(), code, motion="im", episodes=1, seed=0, progress=False)
    assert res.reward_name and np.isfinite(res.history[0]["return"])
    res2 = train(smoke_config(), get_reward("human"), motion="im", episodes=1, seed=0, progress=False)
    assert res2.history[0]["return"] == pytest.approx(res.history[0]["return"])


# ------------------------------------------------------------------------------------------------
# evaluation on fixed seeds
# ------------------------------------------------------------------------------------------------
def test_evaluate_uses_the_same_test_set_for_every_policy_and_motion():
    cfg = smoke_config().scenario
    runs = [evaluate(make_policy(name), cfg, motion=motion, episodes=2, seed=77, keep_records=True, realizations=8)
            for name in ("hover", "random") for motion in ("im", "fm")]
    for r in runs:
        assert r.seeds == (77, 78)
        for rec, ref in zip(r.records, runs[0].records):
            np.testing.assert_array_equal(rec.arrays["ue_pos"], ref.arrays["ue_pos"])
            np.testing.assert_array_equal(rec.arrays["q_start"][0], ref.arrays["q_start"][0])
    hover_im = runs[0]
    assert np.all(hover_im.PER_ep == 0.0)          # IM: realized = target
    assert runs[1].PER_ep_mean > 0                  # FM: the residual flight state leaves errors
    lo, hi = hover_im.S_ep_ci
    assert lo <= hover_im.S_ep_mean <= hi
    json.dumps(hover_im.summary())
    with pytest.raises(ValueError, match="episodes"):
        evaluate(make_policy("hover"), cfg, episodes=0)
    with pytest.raises(ValueError, match="policy"):
        evaluate(object(), cfg, episodes=1)


def test_presets_are_valid_and_hold_every_name():
    from lere.presets import PRESET_NAMES

    assert tuple(TRAIN_PRESETS) == PRESET_NAMES
    episodes = {name: apply_preset(LereConfig(), name).maddpg.episodes for name in PRESET_NAMES}  # validated
    assert episodes["smoke"] < episodes["quick"] < episodes["paper"] and episodes["standard"] == 300
    paper = apply_preset(LereConfig(), "paper")
    assert paper.maddpg.hidden == (256, 256) and paper.scenario.episode_length == 100
    with pytest.raises(ValueError, match="unknown preset"):
        apply_preset(LereConfig(), "huge")


# ------------------------------------------------------------------------------------------------
# CLI
# ------------------------------------------------------------------------------------------------
def test_cli_train_resume_and_evaluate(tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["train", "--preset", "smoke", "--episodes", "2", "--motion", "im", "--out", str(out),
                 "--no-progress"]) == 0
    assert main(["train", "--preset", "smoke", "--out", str(out), "--no-progress"]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert main(["train", "--resume", str(out), "--episodes", "3", "--no-progress"]) == 0
    assert json.loads((out / "run.json").read_text())["episodes_done"] == 3
    assert main(["evaluate", str(out), "--episodes", "2", "--realizations", "8", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "IM (matched)" in text and "FM (mismatched)" in text
    res = json.loads((out / "eval" / "results_N6.json").read_text())
    assert set(res["results"]) == {"fm", "im"} and res["matched"] == "im"
    assert (out / "eval" / "trajectory_fm_N6.png").is_file()
    assert main(["evaluate", str(out), "--antennas", "8", "--force"]) == 2
    assert "train one policy per N" in capsys.readouterr().err
    assert (out / "eval" / "results_N6.json").is_file()  # a failed --force evaluation removes nothing
    base = tmp_path / "kmeans"
    assert main(["evaluate", "--policy", "kmeans-ppa", "--motion", "im", "--episodes", "1", "--realizations", "8",
                 "--antennas", "4", "--out", str(base), "--no-progress"]) == 0
    assert json.loads((base / "results_N4.json").read_text())["n_antennas"] == 4


def test_cli_bad_input(tmp_path, capsys):
    assert main(["train", "--reward", "nope", "--out", str(tmp_path / "a"), "--no-progress"]) == 2
    assert "--reward 'nope' is not a named reward" in capsys.readouterr().err
    assert main(["train", "--reward-file", str(tmp_path / "missing.py"), "--out", str(tmp_path / "b")]) == 2
    assert "does not exist" in capsys.readouterr().err
    bad = tmp_path / "bad.py"
    bad.write_text("import os\nWEIGHTS = {'global': {}, 'local': {}}\n")
    assert main(["train", "--reward-file", str(bad), "--preset", "smoke", "--out", str(tmp_path / "c")]) == 2
    assert capsys.readouterr().err
    assert not (tmp_path / "c").exists()
    assert main(["train", "--resume", str(tmp_path / "nowhere")]) == 2
    assert "not a LERE run" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # argparse's own refusal: --policy lists the baselines
        main(["evaluate", "--policy", "nope", "--out", str(tmp_path / "d")])
    assert exc.value.code == 2
    assert "argument --policy: invalid choice: 'nope'" in capsys.readouterr().err


def test_a_run_records_its_env_version_and_one_of_another_version_is_refused_naming_both(tmp_path, reference_run):
    # a policy is trained for one observation and action layout: loaded into another it would silently act on
    # features it never saw, so the loader names the version it found and the one this lere builds
    meta = json.loads((reference_run.run_dir / "run.json").read_text())
    assert meta["env_version"] == ENV_VERSION
    old = tmp_path / "old"
    shutil.copytree(reference_run.run_dir, old)
    (old / "run.json").write_text(json.dumps({**meta, "env_version": ENV_VERSION - 1}))
    with pytest.raises(ValueError, match=f"env version {ENV_VERSION - 1}, this lere builds env version {ENV_VERSION}"):
        load_run(old)
    with pytest.raises(ValueError, match="env version"):
        train(None, motion="fm", seed=meta["seed"], out=old, resume=True, progress=False)


def test_a_run_from_before_the_version_record_loads_when_its_config_dates_it_after_the_last_layout_change(
        tmp_path, reference_run):
    # runs written before run.json held env_version: one with [maddpg] prior_altitudes (added after the last layout
    # change) is of version 3; an older one is refused, where it once loaded silently with prior_altitudes = 1
    meta = json.loads((reference_run.run_dir / "run.json").read_text())
    del meta["env_version"]
    old = tmp_path / "old"
    shutil.copytree(reference_run.run_dir, old)
    (old / "run.json").write_text(json.dumps(meta))
    assert load_run(old)[0] == load_run(reference_run.run_dir)[0]
    text = (old / "config.toml").read_text()
    assert "prior_altitudes = 7" in text
    (old / "config.toml").write_text(text.replace("prior_altitudes = 7\n", ""))
    with pytest.raises(ValueError, match=f"env version unknown .*this lere builds env version {ENV_VERSION}"):
        load_run(old)


def test_a_run_stored_before_the_learner_sections_loads_its_flat_learner_fields(tmp_path, reference_run):
    # before each learner had its config class, its fields were MaddpgConfig's own, flat in [maddpg]
    old = tmp_path / "old"
    shutil.copytree(reference_run.run_dir, old)
    text = (old / "config.toml").read_text()
    flat = text.replace("\n[maddpg.paper]\n", "\n").replace("\n[maddpg.shared]\n", "\n")
    assert flat != text and "[maddpg.shared]" not in flat
    (old / "config.toml").write_text(flat)
    assert load_run(old)[0] == load_run(reference_run.run_dir)[0]
