"""load_reward against broken and hostile reward code: every one is a typed rejection, never a crash."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lere.rewards import (
    STAGES,
    HybridReward,
    RewardRejected,
    load_reward,
    synthetic_records,
)

GOOD = '''\
import numpy as np
import math
from numpy import linalg

WEIGHTS = {"global": {"S": 1.5, "I": -0.5}, "local": {"near": -1.0, "share": 2.0}}
SCALE = 10.0


def _norm(x):
    return x / SCALE


def global_terms(ctx):
    return {"S": ctx.c.se_mean, "I": math.log10(1.0 + float(np.sum(ctx.interference)) / ctx.noise_power)}


def local_terms(ctx):
    d = linalg.norm(ctx.q_act - ctx.q_tgt, axis=1)
    return {"near": _norm(d), "share": ctx.c.local_se_share}
'''

BODY = '''
def global_terms(ctx):
    return {"S": ctx.c.se_mean}


def local_terms(ctx):
    return {"P": ctx.per}
'''
HEAD = 'import numpy as np\nWEIGHTS = {"global": {"S": 1.0}, "local": {"P": -1.0}}\n'


def variant(global_body: str = 'return {"S": ctx.c.se_mean}', local_body: str = 'return {"P": ctx.per}',
            head: str = HEAD) -> str:
    return (head + "\n\ndef global_terms(ctx):\n" + textwrap.indent(textwrap.dedent(global_body), "    ")
            + "\n\n\ndef local_terms(ctx):\n" + textwrap.indent(textwrap.dedent(local_body), "    ") + "\n")


# (id, code, expected stage, expected line or None, fragment of the reason)
CORPUS = [
    ("not_a_string", 42, "extract", None, "string"),
    ("empty", "   \n", "extract", None, "empty"),
    ("two_fences", "```python\nx = 1\n```\ntext\n```python\ny = 2\n```", "extract", None, "exactly one"),
    ("too_long", "x = 1\n" * 20_000, "extract", None, "characters"),
    ("syntax_error", HEAD + "def global_terms(ctx)\n    return {}\n", "syntax", 3, ""),
    ("deep_nesting_parser", "x = " + "-" * 40_000 + "1\n", "syntax", None, "cannot be parsed"),
    ("deep_nesting_compiler", "x = " + "-" * 1_000 + "1\n", "syntax", None, "RecursionError"),
    ("null_byte", HEAD + "x = 1\x00\n" + BODY, "syntax", None, ""),
    ("lone_surrogate", HEAD + "x = '\ud800'\n" + BODY, "syntax", None, ""),
    ("import_os", "import os\n" + HEAD + BODY, "static", 1, "'os'"),
    ("from_os_import", HEAD + "from os import system\n" + BODY, "static", 3, "'os'"),
    ("import_subprocess_alias", HEAD + "import numpy as np, subprocess as sp\n" + BODY, "static", 3, "subprocess"),
    ("star_import", HEAD + "from numpy import *\n" + BODY, "static", 3, "import *"),
    ("dunder_import", variant('m = __import__("os")\nreturn {"S": 0.0}'), "static", 6, "__import__"),
    ("class_walk", variant('x = ().__class__.__bases__[0].__subclasses__()\nreturn {"S": 0.0}'), "static", 6,
     "__subclasses__"),
    ("builtins_name", variant('b = __builtins__\nreturn {"S": 0.0}'), "static", 6, "__builtins__"),
    ("private_ctx", variant('return {"S": ctx.c._ctx.se_mean}'), "static", 6, "_ctx"),
    ("open_file", variant('open("/etc/passwd")\nreturn {"S": 0.0}'), "static", 6, "'open'"),
    ("eval_call", variant('return {"S": eval("1.0")}'), "static", 6, "'eval'"),
    ("exec_call", variant('exec("x = 1")\nreturn {"S": 0.0}'), "static", 6, "'exec'"),
    ("compile_call", variant('compile("1", "f", "eval")\nreturn {"S": 0.0}'), "static", 6, "'compile'"),
    ("getattr_call", variant('return {"S": getattr(ctx, "se_mean")}'), "static", 6, "'getattr'"),
    ("numpy_load", variant('np.load("x.npy")\nreturn {"S": 0.0}'), "static", 6, ".load"),
    ("numpy_ctypeslib", variant('p = np.ctypeslib\nreturn {"S": 0.0}'), "static", 6, ".ctypeslib"),
    ("numpy_reaches_builtins", variant('b = np.ma.core.builtins\nreturn {"S": 0.0}'), "static", 6, ".builtins"),
    ("operator_attrgetter", variant('g = np.core.numeric.operator.attrgetter("__class__")\nreturn {"S": 0.0}'),
     "static", 6, ".operator"),
    ("from_numpy_import_os", HEAD + "from numpy import os\n" + BODY, "static", 3, "import os"),
    ("setflags_mutation", variant('ctx.se.setflags(write=True)\nreturn {"S": 0.0}'), "static", 6, ".setflags"),
    ("delete_attribute", variant('del np.log2\nreturn {"S": 0.0}'), "static", 6, "assigning to or deleting"),
    ("augmented_attribute", variant('np.pi += 1.0\nreturn {"S": 0.0}'), "static", 6, "'.pi'"),
    ("item_into_module", variant('np.typecodes["All"] = "?"\nreturn {"S": 0.0}'), "static", 6, "'.typecodes'"),
    ("int_literal_too_large", variant('x = 9' + '9' * 30 + '\nreturn {"S": 0.0}'), "static", 6, "31 digits"),
    ("format_escape", variant('s = "{0.__class__}".format(ctx)\nreturn {"S": 0.0}'), "static", 6, ".format"),
    ("global_stmt", variant('global SCALE\nreturn {"S": 0.0}'), "static", 6, "global"),
    ("class_def", HEAD + "class A:\n    pass\n" + BODY, "static", 3, "class"),
    ("top_level_loop", HEAD + "while True:\n    pass\n" + BODY, "static", 3, "While"),
    ("bare_except", variant('try:\n    x = 1\nexcept:\n    x = 2\nreturn {"S": 0.0}'), "static", 8, "bare"),
    ("catch_base_exception", variant('try:\n    x = 1\nexcept BaseException:\n    x = 2\nreturn {"S": 0.0}'),
     "static", 8, "BaseException"),
    ("generator", variant('yield {"S": 0.0}'), "static", 6, "generator"),
    ("no_weights", "import numpy as np\n" + BODY, "weights", None, "must define WEIGHTS"),
    ("weights_not_literal", "W = 1.0\nWEIGHTS = {'global': {'S': W}, 'local': {'P': -1.0}}\n" + BODY, "weights", 2,
     "literal"),
    ("weights_inf", "WEIGHTS = {'global': {'S': 1e999}, 'local': {'P': -1.0}}\n" + BODY, "weights", 1, "finite"),
    ("weights_bool", "WEIGHTS = {'global': {'S': True}, 'local': {'P': -1.0}}\n" + BODY, "weights", 1, "finite"),
    ("weights_missing_local", "WEIGHTS = {'global': {'S': 1.0}}\n" + BODY, "weights", 1, "'local'"),
    ("weights_twice", HEAD + "WEIGHTS = {'global': {'S': 2.0}, 'local': {'P': -1.0}}\n" + BODY, "weights", 3,
     "once"),
    ("weights_shared_name", "WEIGHTS = {'global': {'S': 1.0}, 'local': {'S': -1.0}}\n" + BODY, "weights", 1,
     "both"),
    ("missing_local_terms", HEAD + "\ndef global_terms(ctx):\n    return {'S': 1.0}\n", "signature", None,
     "local_terms"),
    ("two_parameters", HEAD + "\ndef global_terms(ctx, extra):\n    return {}\n\ndef local_terms(ctx):\n"
     "    return {}\n", "signature", 4, "exactly one"),
    ("lambda_rebind", HEAD + BODY + "global_terms = lambda ctx: {}\n", "signature", 10, "rebound"),
    ("runtime_error", variant('return {"S": ctx.no_such_field}'), "runtime", 6, "AttributeError"),
    ("zero_division", variant('x = 1 / 0\nreturn {"S": x}'), "runtime", 6, "ZeroDivisionError"),
    ("mutate_record", variant('ctx.se[0] = 99.0\nreturn {"S": 0.0}'), "static", 6, "item assignment into"),
    ("mutate_record_alias", variant('se = ctx.se\nse[0] = 99.0\nreturn {"S": 0.0}'), "runtime", 7, "read-only"),
    ("set_ctx_attribute", variant('ctx.se = 1\nreturn {"S": 0.0}'), "static", 6, "assigning to or deleting"),
    ("recursion", variant('return f(ctx)', head=HEAD + "\ndef f(x):\n    return f(x)\n"), "runtime", 5,
     "RecursionError"),
    ("unknown_name", variant('return {"S": os.getcwd()}'), "runtime", 6, "NameError"),
    ("infinite_loop", variant('while True:\n    pass'), "timeout", None, "within"),
    ("swallowing_loop", variant('while True:\n    try:\n        x = 1\n    except Exception:\n        pass'),
     "timeout", None, "within"),
    ("huge_allocation", variant('x = np.ones(10**10)\nreturn {"S": float(x[0])}'), "memory", 6, "memory"),
    ("over_the_limit", variant('x = np.ones(6 * 10**7)\nreturn {"S": float(x[0])}'), "memory", 6, "256"),
    ("huge_list", variant('x = [0.0] * (10**10)\nreturn {"S": 0.0}'), "memory", 6, "memory"),
    ("nan_global", variant('return {"S": float("nan")}'), "output", None, "not finite"),
    ("inf_local", variant(local_body='return {"P": ctx.per / 0.0 + np.inf}'), "output", None, "non-finite"),
    ("wrong_shape", variant(local_body='return {"P": np.zeros(ctx.M + 1)}'), "output", None, "shape"),
    ("scalar_local", variant(local_body='return {"P": 1.0}'), "output", None, "array of shape"),
    ("missing_key", variant('return {}'), "output", None, "missing ['S']"),
    ("extra_key", variant('return {"S": 1.0, "T": 2.0}'), "output", None, "undeclared ['T']"),
    ("not_a_dict", variant('return [1.0]'), "output", None, "must return a dict"),
    ("string_value", variant('return {"S": "high"}'), "output", None, "real number"),
    ("complex_local", variant(local_body='return {"P": ctx.per + 1j}'), "output", None, "dtype"),
    ("none_return", variant('x = 1'), "output", None, "dict"),
]


@pytest.mark.parametrize(("code", "stage", "line", "fragment"), [c[1:] for c in CORPUS],
                         ids=[c[0] for c in CORPUS])
def test_corpus_is_rejected_with_a_typed_reason(code: object, stage: str, line: int | None, fragment: str) -> None:
    with pytest.raises(RewardRejected) as info:
        load_reward(code, timeout_s=1.0, memory_mb=256)
    exc = info.value
    assert isinstance(exc, ValueError)
    assert exc.stage == stage, exc
    assert exc.stage in STAGES
    if line is not None:
        assert exc.line == line, exc
    assert fragment in exc.reason, exc


def test_corpus_size() -> None:
    assert len(CORPUS) >= 20
    assert {"syntax", "static", "weights", "signature", "runtime", "timeout", "memory", "output"} <= {
        c[2] for c in CORPUS}


def test_good_code_with_helpers_loads_and_scores() -> None:
    reward = load_reward(GOOD, name="custom_good")
    assert isinstance(reward, HybridReward) and reward.name == "custom_good" and reward.source == GOOD
    rec = synthetic_records(3, seed=4)[1]
    out = reward.evaluate(rec)
    d = np.linalg.norm(rec.q_act - rec.q_tgt, axis=1) / 10.0
    s = float(np.mean(rec.se))
    i = np.log10(1.0 + rec.interference.sum() / rec.noise_power)
    share = (rec.p_dl * rec.beta / ((rec.p_dl * rec.beta).sum(axis=0) + 1e-12 * rec.noise_power)) @ rec.se / (
        rec.se.sum() + 1e-9)
    np.testing.assert_allclose(out.total, 1.5 * s - 0.5 * i - d + 2.0 * share, rtol=1e-9)


def test_fenced_markdown_is_extracted() -> None:
    text = "Here is the reward:\n```python3\n" + GOOD + "```\nIt balances SE and error.\n```text\nnot code\n```"
    assert load_reward(text).weights["local"]["share"] == 2.0


def test_fences_are_lines_of_their_own_and_an_open_block_is_reported() -> None:
    from lere.rewards.screening import fenced_blocks

    text = "Plan:\n```python\nx = 1\n```\n  ```\ny = '```'\n  ```\n```py title\nz = 3"
    assert fenced_blocks(text) == ([("python", "x = 1\n"), ("", "y = '```'\n")], "py")
    assert fenced_blocks("no fences") == ([], None)


def test_custom_check_records_of_another_size() -> None:
    records = synthetic_records(3, n_uavs=3, n_ues=5, seed=8)
    reward = load_reward(GOOD, check_records=records)
    assert reward.evaluate(records[0]).total.shape == (3,)
    # shape-dependent code passes on the default set but fails on records of another M
    fixed = variant(local_body='return {"P": np.zeros(4)}')
    load_reward(fixed)
    with pytest.raises(RewardRejected, match="shape"):
        load_reward(fixed, check_records=records)


def test_no_module_outside_numpy_is_reachable_through_allowed_attributes() -> None:
    """Walk every public attribute chain from numpy and math: each one that yields a non-numpy module
    (numpy's submodules import os, builtins, subprocess, operator ...) must be a banned attribute name."""
    import math
    import types

    from lere.rewards.screening import FORBIDDEN_ATTRS

    seen: set[int] = set()
    queue: list[types.ModuleType] = [np, math]
    leaks = []
    while queue:
        module = queue.pop()
        if id(module) in seen:
            continue
        seen.add(id(module))
        for attr in dir(module):
            if attr.startswith("_") or attr in FORBIDDEN_ATTRS:
                continue
            try:
                value = getattr(module, attr)
            except Exception:  # lazily-imported or deprecated attributes
                continue
            if isinstance(value, types.ModuleType):
                if value.__name__.split(".")[0] == "numpy":
                    queue.append(value)
                elif value.__name__ != "math":
                    leaks.append(f"{module.__name__}.{attr} -> {value.__name__}")
    assert not leaks
    assert len(seen) > 10  # the walk did reach numpy's submodules


def test_every_context_name_is_allowed() -> None:
    import dataclasses

    from lere.record import StepRecord
    from lere.rewards import COMPONENT_NAMES
    from lere.rewards.screening import FORBIDDEN_ATTRS

    names = {f.name for f in dataclasses.fields(StepRecord)} | set(COMPONENT_NAMES) | {"M", "K", "c"}
    assert not names & FORBIDDEN_ATTRS
    fields = {f.name for f in dataclasses.fields(StepRecord)} | {"M", "K"}
    lines = [f"x = ctx.{n}" for n in sorted(fields)] + [f"x = ctx.c.{n}" for n in COMPONENT_NAMES]
    body = "\n".join(lines)
    load_reward(variant(body + '\nreturn {"S": 0.0}'))


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"timeout_s": 0}, "timeout_s"), ({"timeout_s": float("nan")}, "timeout_s"), ({"memory_mb": -1}, "memory_mb"),
    ({"check_records": []}, "check_records"), ({"check_records": [1]}, "check_records\\[0\\]"),
    ({"name": ""}, "name"),
])
def test_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match) as info:
        load_reward(GOOD, **kwargs)
    assert not isinstance(info.value, RewardRejected)


def test_rejection_is_picklable_and_descriptive() -> None:
    import pickle

    exc = RewardRejected("static", "import of 'os' is not allowed", 3)
    back = pickle.loads(pickle.dumps(exc))
    assert (back.stage, back.reason, back.line) == ("static", "import of 'os' is not allowed", 3)
    assert "line 3" in str(back) and "static" in str(back)
    with pytest.raises(ValueError, match="stage must be one of"):
        RewardRejected("bogus", "x")


def test_mutation_is_caught_inside_the_worker() -> None:
    code = variant('se = ctx.se\nse[0] = 99.0\nreturn {"S": 0.0}')
    with pytest.raises(RewardRejected) as info:
        load_reward(code)
    assert info.value.stage == "runtime" and "read-only" in info.value.reason


@pytest.mark.slow
def test_long_c_level_computation_hits_the_cpu_limit() -> None:
    """A single long BLAS call never returns to the interpreter's timer; RLIMIT_CPU ends it."""
    code = variant('x = np.ones((5000, 5000))\ny = x @ x @ x @ x\nreturn {"S": float(y[0, 0])}')
    with pytest.raises(RewardRejected) as info:
        load_reward(code, timeout_s=1.0, memory_mb=1024)
    assert info.value.stage == "timeout"


@settings(max_examples=200, deadline=None)
@given(text=st.text(max_size=300) | st.sampled_from(GOOD.splitlines()).map(lambda line: HEAD + line))
def test_arbitrary_text_never_escapes_as_another_exception(text: str) -> None:
    try:
        load_reward(text, timeout_s=1.0)
    except RewardRejected as exc:
        assert exc.stage in STAGES and exc.reason
    else:  # pragma: no cover - random text that is a valid reward would be a remarkable draw
        pytest.fail("random text was accepted as a reward")


def _weights_reward(weights: str, value: str = "1.0") -> str:
    return textwrap.dedent(f"""\
        import numpy as np
        WEIGHTS = {weights}

        def global_terms(ctx):
            return {{"se": {value}}}

        def local_terms(ctx):
            return {{"per": np.zeros(ctx.M)}}
        """)


@pytest.mark.parametrize("weight", ["1e300", "-1e7"])
def test_weights_outside_the_magnitude_range_are_rejected(weight: str) -> None:
    with pytest.raises(RewardRejected, match=r"WEIGHTS\['global'\]\['se'\] = .* is outside the allowed range "
                                             r"\[-1e\+06, 1e\+06\]") as exc:
        load_reward(_weights_reward(f'{{"global": {{"se": {weight}}}, "local": {{"per": -1.0}}}}'))
    assert exc.value.stage == "weights"


def test_the_largest_allowed_weight_loads() -> None:
    load_reward(_weights_reward('{"global": {"se": 1e6}, "local": {"per": -1.0}}'))


def test_values_beyond_the_stated_magnitude_are_rejected() -> None:
    # MAX_REWARD = 1e9: summed over 1e6 steps and squared (1e30) it stays finite in float32; 1e100 does not
    with pytest.raises(RewardRejected, match=r"global term 'se' = 1e\+100 is outside \[-1e\+09, 1e\+09\] \(summed "
                                             r"over 1000000 steps.* overflows float32") as exc:
        load_reward(_weights_reward('{"global": {"se": 1.0}, "local": {"per": -1.0}}', value="1e100"))
    assert exc.value.stage == "output"
    load_reward(_weights_reward('{"global": {"se": 1.0}, "local": {"per": -1.0}}', value="1e9"))
    with pytest.raises(RewardRejected, match=r"the weighted reward reaches 2e\+09, outside"):
        load_reward(_weights_reward('{"global": {"se": 2.0}, "local": {"per": -1.0}}', value="1e9"))
