"""Reward code as a parsed module: the one reader of its top-level structure (docs/design.md "Reward code interface").

Screening (:mod:`lere.rewards.screening`), the extraction of code from a designer's reply and the offline
designer all ask the same questions of a reward's source: where is ``WEIGHTS`` assigned, which functions
are defined, what does each top-level name refer to. :func:`parse_reward_module` answers them from one walk.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from typing import Any

__all__ = ["RewardModule", "parse_reward_module"]


@dataclass(frozen=True)
class RewardModule:
    """The top level of one reward module's syntax tree."""

    tree: ast.Module
    weights: tuple[ast.Assign, ...]
    """the top-level assignments with ``WEIGHTS`` among their targets, in order"""
    functions: dict[str, tuple[ast.FunctionDef, ...]]
    """top-level function definitions by name, in order"""
    bindings: dict[str, ast.stmt]
    """each name bound at top level by a ``def`` or a plain or annotated assignment, to its last binding"""

    def literal_weights(self) -> Any:
        """The value of the first ``WEIGHTS`` assignment as a literal (``ast.literal_eval``'s errors propagate)."""
        return ast.literal_eval(self.weights[0].value)


def parse_reward_module(code: str, filename: str = "<unknown>") -> RewardModule:
    """Parse ``code`` (a ``SyntaxError`` propagates) and index its top level."""
    tree = ast.parse(code, filename=filename)
    weights: list[ast.Assign] = []
    functions: dict[str, list[ast.FunctionDef]] = {}
    bindings: dict[str, ast.stmt] = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            functions.setdefault(node.name, []).append(node)
            bindings[node.name] = node
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                if isinstance(target, ast.Name):
                    bindings[target.id] = node
            if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "WEIGHTS" for t in targets):
                weights.append(node)
    return RewardModule(tree=tree, weights=tuple(weights), functions={k: tuple(v) for k, v in functions.items()},
                        bindings=bindings)
