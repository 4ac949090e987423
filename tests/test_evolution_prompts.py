"""Prompt templates, the generated environment context and reward-code extraction."""

from __future__ import annotations

import ast
import inspect
import re

import pytest
from hypothesis import given, settings, strategies as st

from lere.config import ScenarioConfig
from lere.evolution import prompts
from lere.evolution.system_prompt import component_docs, step_record_fields, system_message
from lere.evolution.extract import extract_reward_code

CODE = '''import numpy as np

WEIGHTS = {"global": {"S_dl": 1.0}, "local": {"P_F": -0.5}}


def helper(x):
    return np.asarray(x)


def global_terms(ctx):
    return {"S_dl": ctx.c.se_mean}


def local_terms(ctx):
    return {"P_F": helper(ctx.c.per_penalty)}
'''
LEFTOVER = re.compile(r"\$[A-Za-z_]")


def test_every_template_has_placeholders_and_fill_checks_both_directions():
    names = prompts.template_names()
    assert {"system", "environment", "reward_structure", "output_contract", "planner", "reflection",
            "history_round", "feedback_macro", "feedback_micro", "feedback_logic", "feedback_execution",
            "eureka_initial", "eureka_reflection", "eureka_reward_reflection"} <= set(names)
    for name in names:
        wanted = prompts.placeholders(name)
        values = {k: f"<{k}>" for k in wanted}
        text = prompts.fill(name, **values)
        assert not LEFTOVER.search(text), name
        assert all(f"<{k}>" in text for k in wanted)
        if wanted:
            missing = dict(values)
            missing.pop(sorted(wanted)[0])
            with pytest.raises(ValueError, match="missing"):
                prompts.fill(name, **missing)
        with pytest.raises(ValueError, match="unused"):
            prompts.fill(name, **values, not_a_placeholder=1)
    with pytest.raises(ValueError, match="unknown prompt template"):
        prompts.fill("no_such_template")


def test_system_message_is_generated_from_the_code():
    from lere.rewards import NAMED_REWARDS
    from lere.rewards import components

    sc = ScenarioConfig(n_uavs=3, n_ues=7, episode_length=40, se_window=4)
    text = system_message(sc, "fm")
    assert not LEFTOVER.search(text)
    # every StepRecord field and every ctx.c component, with the docstrings from the source
    from lere.record import StepRecord
    import dataclasses

    fields = [f.name for f in dataclasses.fields(StepRecord)]
    assert [name for name, _, _ in step_record_fields()] == fields
    for name, _, doc in step_record_fields():
        assert f"ctx.{name} " in text and doc in text
    for name, doc in component_docs():
        assert f"ctx.c.{name}: {doc}" in text
    assert inspect.getsource(components.exec_se_share) in text
    assert NAMED_REWARDS["human"].strip() in text
    assert "3 quadrotor UAVs" in text and "7 ground users" in text and "T = 40" in text and "last 4 slots" in text
    from lere.env import actions, observation

    assert inspect.getdoc(actions).strip() in text and inspect.getdoc(observation).strip() in text
    assert f"{observation.observation_dim(sc)} features" in text and "ue_rel (21)" in text  # 3K, K = 7
    assert "ideal-motion" in system_message(sc, "im")
    with pytest.raises(ValueError, match="motion"):
        system_message(sc, "teleport")


def test_extraction_takes_the_last_complete_block_with_helpers():
    reply = f"Plan.\n```python\nWEIGHTS = {{}}\n```\nFinal:\n```python\n{CODE}```\nDone."
    ext = extract_reward_code(reply, "stop")
    assert ext.ok and ext.code == CODE and ext.blocks == 2
    assert "def helper" in ext.code  # helpers survive (not Eureka's text-after-last-def)


@pytest.mark.parametrize("reply, finish, stage", [
    ("no code at all", "stop", "no_code"),
    ("```json\n{}\n```", "stop", "no_code"),
    (f"```python\n{CODE}```", "length", "truncated"),
    (f"text\n```python\n{CODE[:60]}", "stop", "truncated"),
    ("```python\ndef global_terms(ctx:\n```", "stop", "syntax"),
    ("```python\nWEIGHTS = {}\ndef global_terms(ctx):\n    return {}\n```", "stop", "interface"),
    ("```python\nWEIGHTS = {}\ndef global_terms(ctx, x):\n    return {}\ndef local_terms(ctx):\n    return {}\n```",
     "stop", "interface"),
])
def test_extraction_failures_have_typed_reasons(reply, finish, stage):
    ext = extract_reward_code(reply, finish)
    assert not ext.ok and ext.stage == stage and ext.reason


@settings(max_examples=60, deadline=None)
@given(before=st.text(alphabet=st.characters(blacklist_characters="`"), max_size=200),
       after=st.text(alphabet=st.characters(blacklist_characters="`"), max_size=200))
def test_code_survives_any_surrounding_prose(before, after):
    ext = extract_reward_code(f"{before}\n```python\n{CODE}```\n{after}")
    assert ext.ok and ext.code == CODE
    ast.parse(ext.code)


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=300))
def test_extraction_never_raises_on_arbitrary_text(text):
    ext = extract_reward_code(text)
    assert ext.ok == (ext.code is not None)
    assert ext.ok or ext.stage in ("truncated", "no_code", "syntax", "interface")
