"""The IM -> FM study (lere.experiments.imfm) at a tiny budget: a part of the study selected by the budget, the
summary's schema, and refused budgets."""

import dataclasses
import json

import pytest

from lere.experiments import reproduce
from lere.experiments.imfm import TEST_CHOICES
from lere.experiments.presets import ImfmBudget, get_preset


def _core(**changes):
    smoke = get_preset("smoke")
    budget = dataclasses.replace(smoke.imfm, **{"learners": ("paper",), "training_choices": ("absolute target in Q",),
                                                "long_factor": None, **changes})
    return dataclasses.replace(smoke, name="smoke-imfm-core", imfm=budget)


def test_a_part_of_the_study_trains_only_what_its_budget_selects(tmp_path):
    reproduce(_core(), out=tmp_path, only=["imfm"], progress=False)
    data = json.loads((tmp_path / "imfm" / "summary.json").read_text())
    assert list(data["learners"]) == ["paper"]
    learner = data["learners"]["paper"]
    for key in ("S_IM_of_IM", "S_FM_of_IM", "S_FM_of_FM", "PER_FM_of_IM", "PER_FM_of_FM"):
        assert isinstance(learner[key], float)
    assert set(learner["delta_drop_pct"]) == {"mean", "ci95"}
    rows = [(r["choice"], r["value"]) for r in data["sensitivity"]]
    # the baseline, every test-time choice, and the one training choice selected (its FM training too)
    assert rows == [("baseline", rows[0][1])] + [(c, v) for c, v, _ in TEST_CHOICES] + [
        ("action form", "absolute target in Q")]
    assert data["sensitivity"][-1]["delta_gain_pct"] is not None
    # 2 motions x 2 action forms x 1 seed, nothing else
    assert len(list((tmp_path / "runs").iterdir())) == 4
    assert data["conclusion"]


def test_a_budget_without_the_papers_learner_or_with_an_unknown_one_is_refused(tmp_path):
    with pytest.raises(ValueError, match="must include 'paper'"):
        ImfmBudget(episodes_paper=2, episodes_default=2, episode_length=6, realizations=16, eval_realizations=16,
                   eval_episodes=2, layouts=(0,), seeds=(0,), learners=("default",))
    with pytest.raises(ValueError, match="unknown learner"):
        reproduce(_core(learners=("paper", "mappo")), out=tmp_path, only=["imfm"], progress=False)
