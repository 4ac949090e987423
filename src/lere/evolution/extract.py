"""Reward code out of a designer's reply: fenced python blocks that parse and define the interface.

The contract is the one stated in ``prompts/output_contract.txt``: a block opens with a line starting
```` ```python ```` (or ```` ```py ````) and closes with ```` ``` ````; the last complete block that
parses and defines ``WEIGHTS``, ``global_terms(ctx)`` and ``local_terms(ctx)`` at module level is
the reward. A reply cut off by the token limit, or with an unclosed block, is rejected as truncated.
Deeper checks (allowed imports, weights, running it on records) are the reward loader's job.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

from lere.rewards.module import RewardModule, parse_reward_module
from lere.rewards.screening import PYTHON_TAGS, fenced_blocks

__all__ = ["Extraction", "extract_reward_code", "REQUIRED_FUNCTIONS"]

REQUIRED_FUNCTIONS: tuple[str, ...] = ("global_terms", "local_terms")


@dataclass(frozen=True)
class Extraction:
    """The extracted code, or why there is none (``stage`` = "truncated", "no_code", "syntax", "interface")."""

    code: str | None
    stage: str | None = None
    reason: str | None = None
    blocks: int = 0
    """python blocks found in the reply"""

    @property
    def ok(self) -> bool:
        return self.code is not None


def _interface_problem(module: RewardModule) -> str | None:
    names = module.bindings
    missing = [n for n in ("WEIGHTS", *REQUIRED_FUNCTIONS) if n not in names]
    if missing:
        return f"the module does not define {missing} at top level"
    for fn in REQUIRED_FUNCTIONS:
        node = names[fn]
        if not isinstance(node, ast.FunctionDef):
            return f"{fn} must be a function"
        args = node.args
        positional = len(args.posonlyargs) + len(args.args)
        if positional - len(args.defaults) != 1 or args.vararg or args.kwonlyargs and any(
                d is None for d in args.kw_defaults):
            return f"{fn} must take exactly one argument (ctx)"
    return None


def extract_reward_code(reply: str, finish_reason: str | None = None) -> Extraction:
    """The reward module in ``reply`` (see the module docstring for the rules)."""
    if not isinstance(reply, str):
        raise ValueError(f"reply must be a string, got {type(reply).__name__}")
    fenced, open_tag = fenced_blocks(reply)
    blocks = [body for tag, body in fenced if tag in PYTHON_TAGS]
    unclosed = open_tag in PYTHON_TAGS
    if finish_reason == "length":
        return Extraction(None, "truncated", "the reply hit the completion-token limit (finish_reason=length)",
                          len(blocks))
    last_problem: tuple[str, str] | None = None
    for block in reversed(blocks):
        try:
            module = parse_reward_module(block)
        except SyntaxError as exc:
            last_problem = last_problem or ("syntax", f"line {exc.lineno}: {exc.msg}")
            continue
        problem = _interface_problem(module)
        if problem is None:
            return Extraction(block.strip("\n") + "\n", blocks=len(blocks))
        last_problem = last_problem or ("interface", problem)
    if unclosed:
        return Extraction(None, "truncated", "the reply ends inside an unclosed ```python block", len(blocks))
    if last_problem is None:
        return Extraction(None, "no_code", "the reply contains no ```python code block", 0)
    return Extraction(None, last_problem[0], last_problem[1], len(blocks))
