"""The one train-then-test job (lere.marl.job) and its test conditions (lere.marl.conditions): the schema its
docstring promises, numbers held against a second computation from the saved episodes, resume, and bad input."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from lere.config import LereConfig
from lere.evolution.offline import PLANNER_GENOMES, render_reward
from lere.evolution.presets import apply_evolve_preset
from lere.jobs import TrainJob, run_job
from lere.marl import job as job_module
from lere.marl.conditions import CONDITIONS, baseline_of, slot_diagnostics, condition_scenario
from lere.marl.job import TRAINER, conditions_of, trajectory_file
from lere.marl.plots import TRAJECTORY_PANELS
from lere.record import EpisodeRecord
from lere.rewards import reward_from_code

CONDITIONS_TESTED = ("im", "fm", "fm_horizon200", "im_v0_15", "fm_v0_15")


def tiny_config() -> LereConfig:
    cfg = apply_evolve_preset(LereConfig(), "smoke")
    return dataclasses.replace(cfg, maddpg=dataclasses.replace(cfg.maddpg, warmup_steps=8))


def make_job(out, motion="im", eval_motions=CONDITIONS_TESTED, code=None, episodes=3) -> TrainJob:
    code = render_reward(PLANNER_GENOMES[1]) if code is None else code
    return TrainJob(name="j", trainer=TRAINER, reward_code=code, config=tiny_config(), seed=2, out=str(out),
                    episodes=episodes, eval_episodes=TRAJECTORY_PANELS + 1, eval_seed=900, motion=motion,
                    eval_motions=tuple(eval_motions))


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    job = make_job(tmp_path_factory.mktemp("job"))
    result = run_job(job)
    assert result["status"] == "ok", result.get("error")
    return job, result


def _documented_keys() -> set[str]:
    """The keys of the schema table in the module's docstring (each row starts with its key)."""
    return set(re.findall(r"^``(\w+)``", job_module.__doc__, flags=re.M))


def test_the_result_has_the_documented_schema(done):
    job, result = done
    documented = _documented_keys()
    assert {"S_ep", "tests", "history", "evaluations", "motion", "seed", "episodes", "policy_dir"} <= documented
    assert set(result) - {"status", "name", "key", "wall_s"} == documented
    assert list(result["tests"]) == list(CONDITIONS_TESTED)
    for condition, test in result["tests"].items():
        motion = CONDITIONS[condition][0]
        assert set(test) == ({"S_ep", "PER_ep", "returns", "slots"} if motion == "fm" else {"S_ep", "PER_ep", "returns"})
        assert len(test["S_ep"]) == len(test["PER_ep"]) == len(test["returns"]) == job.eval_episodes
    assert len(result["history"]) == job.episodes and result["updates"] > 0
    assert result["env_steps"] == job.episodes * job.config.scenario.episode_length
    json.dumps(result, allow_nan=False)


def test_headline_and_returns_agree_with_the_saved_episodes(done):
    """The headline is the training motion's test; S_ep and the returns recomputed from the saved episodes."""
    job, result = done
    headline = result["tests"][job.motion]
    assert result["S_ep"] == pytest.approx(np.mean(headline["S_ep"]), abs=0)
    assert result["PER_ep"] == pytest.approx(np.mean(headline["PER_ep"]), abs=0)
    reward = reward_from_code(job.reward_code)
    window = job.config.scenario.se_window
    assert len(result["eval_records"]) == job.eval_episodes
    for i, rel in enumerate(result["eval_records"]):
        record = EpisodeRecord.load(f"{job.out}/{rel}")
        assert float(np.mean(record.arrays["se_mean"][-window:])) == pytest.approx(headline["S_ep"][i], rel=1e-12)
        assert float(np.mean(record.arrays["per"])) == pytest.approx(headline["PER_ep"][i], rel=1e-12)
        assert reward.score_episode(record).cooperative_return == pytest.approx(headline["returns"][i], rel=1e-9)


def test_slot_diagnostics_and_trajectories_of_the_fm_test(done):
    job, result = done
    slots = result["tests"]["fm"]["slots"]
    assert len(slots["move"]) == job.config.scenario.episode_length
    assert slots["drift"][0] == 0.0 and all(np.isfinite(slots["per"]))
    assert sorted(slots["move_quantiles"]["all"]) == slots["move_quantiles"]["all"]
    for i in range(TRAJECTORY_PANELS):
        with np.load(f"{job.out}/{trajectory_file(i)}") as data:
            assert set(data.files) == {"q_tgt", "q_act", "q_start", "se_mean", "ue_pos"}
            assert data["q_act"].shape == (job.config.scenario.episode_length, job.config.scenario.n_uavs, 3)
    assert not (Path(job.out) / trajectory_file(TRAJECTORY_PANELS)).exists()  # the first panels only


def test_slot_diagnostics_against_a_direct_computation(done):
    """Two IM test episodes of the policy, diagnosed by the module and by a loop over slots."""
    job, _ = done
    records = [EpisodeRecord.load(f"{job.out}/eval/seed_{900 + i}.npz") for i in range(2)]
    got = slot_diagnostics(records)
    n_slots, n_uavs = records[0].arrays["q_tgt"].shape[:2]
    for t in range(n_slots):
        moves = [np.linalg.norm(r.arrays["q_tgt"][t, m] - r.arrays["q_start"][t, m]) for r in records
                 for m in range(n_uavs)]
        assert got["move"][t] == pytest.approx(np.mean(moves), rel=1e-9)
        jumps = [0.0 if t == 0 else np.linalg.norm(r.arrays["q_tgt"][t, m] - r.arrays["q_tgt"][t - 1, m])
                 for r in records for m in range(n_uavs)]
        assert got["drift"][t] == pytest.approx(np.mean(jumps), rel=1e-9, abs=1e-12)
    with pytest.raises(ValueError, match="at least one test episode"):
        slot_diagnostics([])


def test_a_job_killed_after_training_resumes_from_its_checkpoint(done, tmp_path):
    """Only the training's folder survives: the job tests again without retraining, to the same result."""
    import shutil

    job, result = done
    again = dataclasses.replace(job, out=str(tmp_path / "again"))
    shutil.copytree(f"{job.out}/train", tmp_path / "again" / "train")
    resumed = run_job(again)
    assert resumed["status"] == "ok", resumed.get("error")
    assert resumed["tests"] == result["tests"] and resumed["evaluations"] == result["evaluations"]
    assert [r["S_ep"] for r in resumed["history"]] == [r["S_ep"] for r in result["history"]]


def test_every_condition_changes_only_what_its_name_says():
    base = LereConfig().scenario
    for name, (motion, _) in CONDITIONS.items():
        got_motion, sc = condition_scenario(base, name)
        assert got_motion == motion == name[:2]
        changed = {f.name for f in dataclasses.fields(sc) if getattr(sc, f.name) != getattr(base, f.name)}
        flight = {f.name for f in dataclasses.fields(sc.flight) if getattr(sc.flight, f.name) != getattr(base.flight, f.name)}
        expected = {"im": set(), "fm": set(), "fm_horizon200": {"flight"}, "fm_horizon400": {"flight"},
                    "fm_nocap": {"flight"}, "fm_px4": {"flight"}, "fm_v0_0": {"max_initial_speed"},
                    "fm_v0_15": {"max_initial_speed"}, "im_v0_0": {"max_initial_speed"},
                    "im_v0_15": {"max_initial_speed"}, "fm_hidden": {"observe_flight_state"}}[name]
        assert changed == expected, name
        if name.startswith("fm_horizon"):
            assert flight == {"n_steps"} and sc.flight.n_steps == int(name[len("fm_horizon"):])
    assert baseline_of("fm_v0_15") == "im_v0_15" and baseline_of("fm_px4") == "im" and baseline_of("fm") == "im"


def test_bad_conditions_are_refused_before_any_training(tmp_path):
    with pytest.raises(ValueError, match=r"unknown test condition\(s\) \['fm_fast'\]; valid: \['im', 'fm'"):
        conditions_of(make_job(tmp_path, eval_motions=("fm", "fm_fast")))
    with pytest.raises(ValueError, match="must include the training motion 'im'"):
        conditions_of(make_job(tmp_path, eval_motions=("fm",)))
    assert conditions_of(make_job(tmp_path, motion="fm", eval_motions=())) == ("fm",)
    result = run_job(make_job(tmp_path / "bad", eval_motions=("fm",)))
    assert result["status"] == "failed" and "training motion" in result["error"]
    assert not (tmp_path / "bad" / "train").exists()
