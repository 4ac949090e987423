"""The designer interface: one :class:`DesignRequest` in, one :class:`DesignReply` out, and the errors a designer
raises. The designers themselves are :mod:`lere.evolution.designers` (OpenAI-compatible) and
:mod:`lere.evolution.offline` (rule-based); both depend on this module only, never on each other.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any, Protocol

__all__ = ["DesignRequest", "DesignReply", "Designer", "DesignerError", "BudgetExceeded", "DesignerUnreachable"]


@dataclass(frozen=True)
class DesignRequest:
    """Everything a designer may use to write one candidate."""

    method: str
    """"lere" or "eureka\""""
    round_index: int
    """0 = the initial (planner) round"""
    candidate_index: int
    """0-based index of the candidate within the round"""
    n_candidates: int
    messages: tuple[Mapping[str, str], ...]
    """chat messages (system, user) rendered from the templates"""
    feedback: Mapping[str, Any] | None = None
    """structured feedback the messages were rendered from (None in the initial round)"""
    seed: int = 0


@dataclass(frozen=True)
class DesignReply:
    """One reply and its cost."""

    text: str
    finish_reason: str | None
    designer: str
    model: str
    prompt_tokens: int = 0
    completion_tokens: int = 0
    attempts: int = 1
    """requests sent for this reply (1 + retries)"""
    is_llm: bool = True
    notes: tuple[str, ...] = ()
    """the offline designer's reasons for its edits"""

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), "notes": list(self.notes)}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> DesignReply:
        return cls(**{**data, "notes": tuple(data.get("notes", ()))})


class Designer(Protocol):
    name: str
    is_llm: bool

    def propose(self, request: DesignRequest) -> DesignReply: ...


class DesignerError(RuntimeError):
    """A request that could not be completed: the attempts made and the tokens they used."""

    def __init__(self, message: str, attempts: int, prompt_tokens: int = 0, completion_tokens: int = 0) -> None:
        super().__init__(f"{message} (after {attempts} attempt(s), {prompt_tokens}+{completion_tokens} tokens)")
        self.attempts = attempts
        self.prompt_tokens = prompt_tokens
        self.completion_tokens = completion_tokens


class BudgetExceeded(DesignerError):
    """The next request would exceed ``max_queries`` or ``max_tokens_total``; it was not sent."""


class DesignerUnreachable(DesignerError):
    """No attempt reached a server (connection refused, no route, DNS): the endpoint is down or wrong.

    Unlike a server's own error this says nothing about the candidate, so the loop stops the run as
    failed instead of recording the candidate, and ``--resume`` asks again."""
