"""Prompt templates: text files in ``prompts/`` with ``string.Template`` placeholders (``$name``).

One file per role or stage (system role and task, environment context, hybrid reward structure,
output contract, planner, reflection, history entry, the macro / micro / logic / executability
feedback, and the EUREKA prompts). :func:`fill` refuses a missing value *and* an unused one, so a
template and its caller cannot drift apart silently; nothing is left unfilled.
"""

from __future__ import annotations

import string
from functools import cache
from pathlib import Path

__all__ = ["PROMPT_DIR", "template_names", "placeholders", "fill"]

PROMPT_DIR: Path = Path(__file__).with_name("prompts")


def template_names() -> tuple[str, ...]:
    """Names (file stems) of every prompt template."""
    return tuple(sorted(p.stem for p in PROMPT_DIR.glob("*.txt")))


@cache
def _template(name: str) -> string.Template:
    path = PROMPT_DIR / f"{name}.txt"
    if not path.is_file():
        raise ValueError(f"name: unknown prompt template {name!r}; valid: {list(template_names())}")
    template = string.Template(path.read_text(encoding="utf-8"))
    if not template.is_valid():
        raise ValueError(f"prompt template {path} has a malformed placeholder")
    return template


def placeholders(name: str) -> frozenset[str]:
    """The ``$name`` placeholders of template ``name``."""
    return frozenset(_template(name).get_identifiers())


def fill(template: str, /, **values: object) -> str:
    """Template ``template`` with every placeholder replaced by ``str(value)``.

    Raises ``ValueError`` naming the placeholders that are missing or were given but are unused.
    """
    wanted = placeholders(template)
    missing = sorted(wanted - set(values))
    unused = sorted(set(values) - wanted)
    if missing or unused:
        raise ValueError(f"prompt {template!r}: missing values for {missing}, unused values {unused}")
    return _template(template).substitute({k: str(v) for k, v in values.items()})
