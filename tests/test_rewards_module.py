"""parse_reward_module: the top level of reward code, checked against the source written out by line."""

import ast

import pytest

from lere.rewards import NAMED_REWARDS, parse_reward_module

CODE = '''"""doc"""
import numpy as np

WEIGHTS = {"global": {"S_dl": 1.0}, "local": {"P_C": -0.5}}
SCALE: float = 2.0


def global_terms(ctx):
    return {"S_dl": ctx.c.se_mean}


def local_terms(ctx):
    return {"P_C": ctx.per}


def local_terms(ctx):
    return {"P_C": 2 * ctx.per}
'''


def test_top_level_index():
    m = parse_reward_module(CODE)
    assert [n.lineno for n in m.weights] == [4]
    assert m.literal_weights() == {"global": {"S_dl": 1.0}, "local": {"P_C": -0.5}}
    assert {k: [f.lineno for f in v] for k, v in m.functions.items()} == {"global_terms": [8], "local_terms": [12, 16]}
    # the last binding wins, as at run time
    assert {k: v.lineno for k, v in m.bindings.items()} == {"WEIGHTS": 4, "SCALE": 5, "global_terms": 8,
                                                           "local_terms": 16}
    assert isinstance(m.tree, ast.Module) and len(m.tree.body) == 7


def test_every_named_reward_declares_its_weights():
    for name, code in NAMED_REWARDS.items():
        m = parse_reward_module(code)
        assert len(m.weights) == 1, name
        assert set(m.literal_weights()) == {"global", "local"}, name
        assert set(m.functions) >= {"global_terms", "local_terms"}, name


def test_no_weights_and_syntax_errors():
    assert parse_reward_module("x = 1\n").weights == ()
    with pytest.raises(SyntaxError):
        parse_reward_module("def f(:\n")
