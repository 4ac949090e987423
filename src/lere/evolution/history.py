"""The history context H of Algorithm 2: per round R_i*, its feedback and the RLAC-failed rewards.

After each round the loop appends the round's best reward, its logic / macro / micro feedback and
the rewards that failed RLAC; the historical best is marked ``R_opt``. Rendering honours the
ablations: disabled feedback kinds are left out, and without context only the latest round is shown
(the current-iteration feedback, as the paper's "w/o Context").
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from lere.evolution.prompts import fill

__all__ = ["RoundEntry", "HistoryContext", "FEEDBACK_KINDS"]

FEEDBACK_KINDS: tuple[str, ...] = ("logic", "macro", "micro")


@dataclass(frozen=True)
class RoundEntry:
    """What one round leaves in H."""

    round_index: int
    best_name: str | None
    """None when no candidate of the round trained successfully"""
    best_code: str | None
    s_ep: float | None
    per_ep: float | None
    feedback: Mapping[str, str]
    """kind ("logic", "macro", "micro", "execution") -> rendered text"""
    rlac_failed: Sequence[Mapping[str, str]] = ()
    """[{"name", "code", "reason"}] of the round's RLAC-failed rewards"""

    def to_json(self) -> dict[str, Any]:
        return {"round_index": self.round_index, "best_name": self.best_name, "best_code": self.best_code,
                "s_ep": self.s_ep, "per_ep": self.per_ep, "feedback": dict(self.feedback),
                "rlac_failed": [dict(r) for r in self.rlac_failed]}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> RoundEntry:
        return cls(data["round_index"], data["best_name"], data["best_code"], data["s_ep"], data["per_ep"],
                   dict(data["feedback"]), tuple(dict(r) for r in data["rlac_failed"]))


@dataclass
class HistoryContext:
    """H: the rounds so far and which one holds R_opt."""

    entries: list[RoundEntry] = field(default_factory=list)

    def append(self, entry: RoundEntry) -> None:
        if any(e.round_index == entry.round_index for e in self.entries):
            raise ValueError(f"round {entry.round_index} is already in the history")
        self.entries.append(entry)

    @property
    def opt(self) -> RoundEntry | None:
        """The round whose best reward has the highest evaluation S_ep (R_opt); earliest on ties."""
        trained = [e for e in self.entries if e.s_ep is not None]
        return max(trained, key=lambda e: (e.s_ep, -e.round_index)) if trained else None

    def render(self, kinds: Sequence[str] = FEEDBACK_KINDS, context: bool = True) -> str:
        """H as prompt text: every round (``context``) or only the latest, with the enabled feedback."""
        entries = self.entries if context else self.entries[-1:]
        opt = self.opt
        blocks = []
        for e in entries:
            # executability failures are reported for the latest round only (by the caller)
            feedback = "\n".join(e.feedback[k].strip("\n") for k in kinds if e.feedback.get(k))
            failed = ""
            if e.rlac_failed and "logic" in kinds:
                failed = "RLAC-failed rewards of this round:\n" + "\n".join(
                    f"{r['name']} ({r['reason']}):\n```python\n{r['code'].strip()}\n```" for r in e.rlac_failed)
            if e.best_name is None:
                blocks.append(f"--- Round {e.round_index}: no candidate trained ---\n{feedback}\n{failed}".strip())
                continue
            blocks.append(fill("history_round", round_index=e.round_index, best_name=e.best_name,
                               opt_mark=" = R_opt (historical best)" if e is opt else "",
                               s_ep=f"{e.s_ep:.4g}", per_ep=f"{e.per_ep:.4g}", code=e.best_code.strip(),
                               feedback=feedback, rlac_failed=failed).strip())
        return "History context:\n" + "\n\n".join(blocks) if blocks else "History context: (empty)"

    def to_json(self) -> list[dict[str, Any]]:
        return [e.to_json() for e in self.entries]

    @classmethod
    def from_json(cls, data: Sequence[Mapping[str, Any]]) -> HistoryContext:
        return cls([RoundEntry.from_json(d) for d in data])
