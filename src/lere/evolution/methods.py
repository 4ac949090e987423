"""What makes LERE and EUREKA differ, as two classes behind one protocol; the driver is :mod:`lere.evolution.loop`.

A method writes the user message of each design request, the structured feedback an offline designer
reads, the extra reflection on a round's best, and says whether candidates face RLAC on the offline
bank. Everything else (design -> screen -> train -> summarise, the files, resume) is the driver's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from lere.evolution.feedback import eureka_reflection
from lere.evolution.history import HistoryContext
from lere.evolution.prompts import fill

__all__ = ["EvolutionMethod", "LereMethod", "EurekaMethod", "make_method", "METHODS"]

_FOCUS = ("the team SE objective and the interference it suffers", "the individual SE contribution of each UAV",
          "the flight executability of the commanded targets")


class EvolutionMethod(Protocol):
    """A reward-evolution method; ``prev`` is the previous round's ``round.json`` (None in round 0)."""

    name: str
    rlac: bool
    """screen executable candidates with RLAC on the offline bank (the driver collects it)"""

    def user_message(self, r: int, c: int, n: int, prev: Mapping[str, Any] | None, history: HistoryContext) -> str:
        """The user message of candidate ``c`` of ``n`` in round ``r``."""
        ...

    def structured_feedback(self, prev: Mapping[str, Any], history: HistoryContext, tried: list[str],
                            stagnation: int) -> dict[str, Any]:
        """The feedback of a round after the first as data (for designers that read it instead of text)."""
        ...

    def reflection(self, name: str, evaluations: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        """Feedback entries beyond macro/micro/logic for the round's best (keys of ``round.json``'s feedback)."""
        ...


def _execution(prev: Mapping[str, Any]) -> str:
    return "\n".join(e["text"] for e in prev["feedback"].get("execution", []))


@dataclass(frozen=True)
class LereMethod:
    """Algorithm 2: planner, then reflective evolution over the history context; RLAC screening; the ablation
    switches ``macro / micro / logic / context`` of ``EvolutionConfig``."""

    evo: Any
    name: str = "lere"
    rlac: bool = True

    def _hint(self, c: int, n: int) -> str:
        if n == 1:
            return ""
        return f" Make this candidate differ from the others of the round by emphasising {_FOCUS[c % len(_FOCUS)]}."

    def user_message(self, r: int, c: int, n: int, prev: Mapping[str, Any] | None, history: HistoryContext) -> str:
        if prev is None:
            return fill("planner", candidate_index=c + 1, n_candidates=n, diversity_hint=self._hint(c, n))
        kinds = [k for k in ("logic", "macro", "micro") if getattr(self.evo, k)]
        execution = _execution(prev)
        best = prev["best"]
        return fill("reflection", round_index=r, best_name=best["name"] if best else "none (nothing trained)",
                    history=history.render(kinds, context=self.evo.context),
                    execution=(execution + "\n") if execution else "", candidate_index=c + 1, n_candidates=n,
                    diversity_hint=self._hint(c, n))

    def structured_feedback(self, prev: Mapping[str, Any], history: HistoryContext, tried: list[str],
                            stagnation: int) -> dict[str, Any]:
        fb, latest, opt = prev["feedback"], prev["best"], history.opt
        base: Mapping[str, Any] | None = latest
        if self.evo.context and opt is not None and (latest is None or opt.s_ep > latest["S_ep"]):
            base = {"name": opt.best_name, "code": opt.best_code, "S_ep": opt.s_ep, "PER_ep": opt.per_ep}
        return {"tried": tried, "stagnation": stagnation, "base": base,
                "macro": fb.get("macro") if self.evo.macro else None,
                "micro": fb.get("micro") if self.evo.micro else None,
                "logic": fb.get("logic", []) if self.evo.logic else [],
                "execution": fb.get("execution", [])}

    def reflection(self, name: str, evaluations: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        return {}


@dataclass(frozen=True)
class EurekaMethod:
    """The EUREKA baseline: Eureka's reward reflection on the previous round's best replaces the context; no RLAC."""

    evo: Any
    name: str = "eureka"
    rlac: bool = False

    def user_message(self, r: int, c: int, n: int, prev: Mapping[str, Any] | None, history: HistoryContext) -> str:
        if prev is None:
            return fill("eureka_initial", candidate_index=c + 1, n_candidates=n)
        best = prev["best"]
        if best is None:
            return (fill("eureka_initial", candidate_index=c + 1, n_candidates=n)
                    + "\nNone of the previous round's rewards trained. Errors:\n" + _execution(prev))
        counts = prev["counts"]
        summary = (f"Of {counts['generated']} generated rewards, {counts['executable']} were executable and "
                   f"{counts['trained']} trained; the best by evaluation S_ep was {best['name']} "
                   f"(S_ep {best['S_ep']:.4g} bit/s/Hz, PER_ep {best['PER_ep']:.4g}).")
        reflection = prev["feedback"].get("eureka", {}).get("text", "")
        return fill("eureka_reflection", summary=summary, code=best["code"].strip(), reflection=reflection,
                    candidate_index=c + 1, n_candidates=n)

    def structured_feedback(self, prev: Mapping[str, Any], history: HistoryContext, tried: list[str],
                            stagnation: int) -> dict[str, Any]:
        fb = prev["feedback"]
        return {"base": prev["best"], "macro": fb.get("macro"), "execution": fb.get("execution", []),
                "tried": tried, "stagnation": stagnation}

    def reflection(self, name: str, evaluations: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        return {"eureka": eureka_reflection(name, evaluations)}


METHODS: dict[str, type] = {"lere": LereMethod, "eureka": EurekaMethod}


def make_method(evo: Any) -> EvolutionMethod:
    """The method ``evo.method`` names, configured by ``evo`` (an ``EvolutionConfig``)."""
    if evo.method not in METHODS:
        raise ValueError(f"unknown evolution method {evo.method!r}; valid: {sorted(METHODS)}")
    return METHODS[evo.method](evo)
