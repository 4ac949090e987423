"""The records of an evolution run: the result, one candidate's files, and reading them back.

Shared by the driver (:mod:`lere.evolution.loop`), the methods and the report; see the loop's module
docstring for the run directory they describe.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lere.io import NotARunFolder

__all__ = ["EvolutionResult", "Candidate", "load_result", "read_json", "RUN_FORMAT", "TIE_S_EP"]

RUN_FORMAT = "lere-evolution-run-v1"
TIE_S_EP = 1e-3
"""candidates whose evaluation S_ep differ by less [bit/s/Hz] are reported as tied: the 4 significant digits
shown, and far below the spread over a few test episodes"""


@dataclass
class EvolutionResult:
    """What an evolution run produced (also ``result.json`` in the run directory)."""

    method: str
    out: Path
    designer: str
    is_llm: bool
    best_name: str | None
    """R_opt's candidate name (None when no candidate ever trained)"""
    best_code: str | None
    """R_opt as reward code"""
    best_metrics: dict[str, Any]
    """{"S_ep", "PER_ep", "round"} of R_opt's policy on the test seeds"""
    best_policy_dir: Path | None
    """the training run of R_opt's policy (``checkpoint.pt``; load with ``lere.marl.load_run``)"""
    rounds: list[dict[str, Any]]
    """per round: candidates (reply, screening, training), R_i*, feedback (text and data)"""
    accounting: dict[str, Any]
    """queries, prompt/completion tokens, generated, executable, executability rate, RLAC pass rate, wall time"""
    status: str = "complete"
    """"complete", "budget_exhausted" or "failed\""""
    error: str | None = None
    """why a failed run stopped (the designer's connection error)"""

    @property
    def per_round_best(self) -> list[dict[str, Any] | None]:
        """R_i* of every round: {"name", "S_ep", "PER_ep"} (None for a round where nothing trained)."""
        out = []
        for r in self.rounds:
            b = r.get("best")
            out.append(None if b is None else {"round": r["round"], "name": b["name"], "S_ep": b["S_ep"],
                                               "PER_ep": b["PER_ep"], "tied_with": b.get("tied_with", []),
                                               "updates": b.get("updates", {})})
        return out

    def to_json(self) -> dict[str, Any]:
        return {"format": RUN_FORMAT, "method": self.method, "out": str(self.out), "designer": self.designer,
                "is_llm": self.is_llm, "best_name": self.best_name, "best_code": self.best_code,
                "best_metrics": self.best_metrics,
                "best_policy_dir": None if self.best_policy_dir is None else str(self.best_policy_dir),
                "per_round_best": self.per_round_best, "accounting": self.accounting, "status": self.status,
                "error": self.error, "rounds": self.rounds}


def load_result(out: str | Path) -> EvolutionResult:
    """Read ``result.json`` of a finished run."""
    path = Path(out) / "result.json"
    if not path.is_file():
        raise NotARunFolder(f"{str(out)!r} holds no finished evolution run (no result.json)")
    d = json.loads(path.read_text(encoding="utf-8"))
    return EvolutionResult(method=d["method"], out=Path(d["out"]), designer=d["designer"], is_llm=d["is_llm"],
                           best_name=d["best_name"], best_code=d["best_code"], best_metrics=d["best_metrics"],
                           best_policy_dir=None if d["best_policy_dir"] is None else Path(d["best_policy_dir"]),
                           rounds=d["rounds"], accounting=d["accounting"], status=d["status"],
                           error=d.get("error"))


def read_json(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


@dataclass
class Candidate:
    """One candidate of a round, as far as it got: designer reply, screening verdict, training outcome."""

    index: int
    name: str
    folder: Path
    reply: dict[str, Any] | None = None
    screen: dict[str, Any] | None = None
    outcome: dict[str, Any] | None = None
    code: str | None = None

    def summary(self) -> dict[str, Any]:
        """The candidate's line in ``round.json``: reply, screening, training."""
        rep, s, o = self.reply, self.screen, self.outcome
        return {"name": self.name,
                "designer_ok": None if rep is None else rep["ok"],
                "designer_error": None if rep is None or rep["ok"] else rep["error"],
                "finish_reason": None if rep is None or not rep["ok"] else rep["finish_reason"],
                "prompt_tokens": 0 if rep is None else rep["prompt_tokens"],
                "completion_tokens": 0 if rep is None else rep["completion_tokens"],
                "notes": [] if rep is None or not rep["ok"] else rep.get("notes", []),
                "code": self.code,
                "executable": None if s is None else s["executable"],
                "screen_stage": None if s is None else s["stage"], "screen_reason": None if s is None else s["reason"],
                "rlac_passed": None if s is None or s["rlac"] is None else s["rlac"]["passed"],
                "rlac_margin": None if s is None or s["rlac"] is None else s["rlac"]["margin"],
                "train_status": None if o is None else o["status"],
                "train_error": None if o is None else o.get("error"),
                "S_ep": None if o is None else o.get("S_ep"), "PER_ep": None if o is None else o.get("PER_ep"),
                "train_wall_s": None if o is None else o.get("wall_s")}
