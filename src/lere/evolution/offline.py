"""The offline designer: deterministic, rule-based reward design from the same structured feedback.

NOT an LLM. It makes the whole loop runnable and testable without a network, and it is labelled
as such in every reply, log and report (``is_llm = False``). It writes hybrid rewards from a fixed
catalogue of the ``ctx.c`` components and edits components and weights by rules that mirror the
paper's evolution case (Table "Hybrid Reward Evolution"):

* initial round: three planner templates (the paper's R_0* structure; SE share + barrier; state-
  coupled PER), jittered deterministically beyond the third candidate;
* high PER_ep (macro)      -> replace P^F by the state-coupled P^C-F, or strengthen P^C-F, and couple
  the SE share to the flight error (B^L-SE -> B^exec-SE);
* inter-agent disparity (macro) or SE share not rewarded (micro) -> add / strengthen a local SE share;
* position error not penalised per UAV (micro) -> strengthen the flight penalty;
* a dominant non-SE term (macro) -> halve it; a busy hard boundary penalty -> the smooth barrier;
* an RLAC failure (logic)  -> repair the component that gave the poor episode the larger share
  (halve it) and raise the SE weight, in the failed reward itself (one candidate) and in the base;
* never a reward that was already trained: a repeat (a revision of R_opt that did not beat it comes
  back unchanged otherwise) has its weights jittered, more widely the longer R_opt has stood.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import numpy as np

from lere.evolution.design import DesignReply, DesignRequest
from lere.rewards.module import parse_reward_module

__all__ = ["OfflineDesigner", "TERMS", "PLANNER_GENOMES", "render_reward", "parse_weights"]

# term name -> (part, ctx.c attribute)
TERMS: dict[str, tuple[str, str]] = {
    "S_dl": ("global", "se_mean"),
    "P_interf": ("global", "interference_penalty"),
    "B_beta": ("global", "channel_gain_incentive"),
    "B_L_SE": ("local", "local_se_share"),
    "B_exec_SE": ("local", "exec_se_share"),
    "P_F": ("local", "per_penalty"),
    "P_C_F": ("local", "coupled_flight_penalty"),
    "P_bou": ("local", "boundary_penalty"),
    "P_bar": ("local", "barrier_penalty"),
    "P_c": ("local", "collision_penalty"),
    "P_pos": ("local", "position_error_penalty"),
}

Genome = dict[str, dict[str, float]]

PLANNER_GENOMES: tuple[Genome, ...] = (
    {"global": {"S_dl": 1.3}, "local": {"P_bou": -0.5, "P_F": -0.7, "P_c": -1.0}},
    {"global": {"S_dl": 1.0, "P_interf": -0.3}, "local": {"B_L_SE": 1.0, "P_F": -1.0, "P_bar": -1.0, "P_c": -1.0}},
    {"global": {"S_dl": 1.5}, "local": {"P_C_F": -1.0, "P_bou": -1.0, "P_c": -1.0}},
)


def render_reward(genome: Genome, notes: tuple[str, ...] = ()) -> str:
    """Reward module text for ``genome`` (comments carry the designer's reasons)."""
    lines = ["# Offline designer (rule-based, not an LLM)."]
    lines += [f"# - {n}" for n in notes]
    weights = {p: {k: round(float(w), 4) for k, w in genome[p].items()} for p in ("global", "local")}
    lines += ["", f"WEIGHTS = {weights!r}", "", "", "def global_terms(ctx):", "    return {"]
    lines += [f"        {k!r}: ctx.c.{TERMS[k][1]}," for k in genome["global"]]
    lines += ["    }", "", "", "def local_terms(ctx):", "    return {"]
    lines += [f"        {k!r}: ctx.c.{TERMS[k][1]}," for k in genome["local"]]
    lines += ["    }", ""]
    return "\n".join(lines)


def parse_weights(code: str) -> Genome | None:
    """The literal WEIGHTS of reward code restricted to catalogue terms (None when absent)."""
    try:
        module = parse_reward_module(code)
    except SyntaxError:
        return None
    if not module.weights:
        return None
    try:
        w = module.literal_weights()
    except ValueError:
        return None
    genome = {p: {k: float(v) for k, v in dict(w.get(p, {})).items() if TERMS.get(k, ("",))[0] == p}
              for p in ("global", "local")}
    if "S_dl" not in genome["global"]:
        genome["global"] = {"S_dl": 1.0, **genome["global"]}
    return genome


def _replace(genome: Genome, old: str, new: str, factor: float = 1.0) -> None:
    part = TERMS[old][0]
    items = [(new if k == old else k, w * factor if k == old else w) for k, w in genome[part].items()]
    genome[part] = dict(items)


def _scale(genome: Genome, term: str, factor: float) -> None:
    genome[TERMS[term][0]][term] *= factor


def _has(genome: Genome, term: str) -> bool:
    return term in genome[TERMS[term][0]]


def _jitter(genome: Genome, rng: np.random.Generator, sigma: float) -> None:
    for part in ("global", "local"):
        for k in genome[part]:
            genome[part][k] *= float(np.exp(rng.normal(0.0, sigma)))


def _key(genome: Genome) -> tuple:
    """What makes two rewards the same: their terms and weights (to the 4 decimals the code prints)."""
    return tuple(tuple(sorted((k, round(float(w), 4)) for k, w in genome[p].items())) for p in ("global", "local"))


class OfflineDesigner:
    """Deterministic rule-based designer (see the module docstring). Not an LLM."""

    name = "offline"
    is_llm = False

    def _edit(self, base: Genome, fb: Mapping[str, Any]) -> tuple[Genome, list[str]]:
        g = copy.deepcopy(base)
        notes: list[str] = []
        macro, micro = fb.get("macro"), fb.get("micro")
        if macro:
            if macro["per_high"]:
                if _has(g, "P_F"):
                    _replace(g, "P_F", "P_C_F", 1.2)
                    notes.append("high PER_ep: P_F -> state-coupled P_C_F (x1.2)")
                elif _has(g, "P_C_F"):
                    _scale(g, "P_C_F", 1.5)
                    notes.append("high PER_ep: P_C_F x1.5")
                else:
                    g["local"]["P_C_F"] = -1.0
                    notes.append("high PER_ep: add P_C_F = -1")
                if _has(g, "B_L_SE"):
                    _replace(g, "B_L_SE", "B_exec_SE")
                    notes.append("high PER_ep: B_L_SE -> flight-coupled B_exec_SE")
            if macro["disparity_high"] and not (_has(g, "B_L_SE") or _has(g, "B_exec_SE")):
                term = "B_exec_SE" if macro["per_high"] else "B_L_SE"
                g["local"][term] = 1.2
                notes.append(f"inter-agent disparity: add local SE contribution {term} = 1.2")
            dom = str(macro["dominant_component"]).split(":", 1)[-1]
            if macro["dominant_share"] > 0.6 and dom in TERMS and dom != "S_dl" and _has(g, dom):
                _scale(g, dom, 0.5)
                notes.append(f"{dom} dominates the reward: x0.5")
            if any("bou" in k for k in macro["boundary_active"]) and _has(g, "P_bou"):
                _replace(g, "P_bou", "P_bar", 2.0)
                notes.append("boundary penalty busy: hard P_bou -> smooth barrier P_bar (x2)")
        if micro:
            if micro["share_misaligned"]:
                term = "B_exec_SE" if _has(g, "B_exec_SE") else "B_L_SE"
                if _has(g, term):
                    _scale(g, term, 1.3)
                    notes.append(f"micro: SE share not rewarded per UAV: {term} x1.3")
                else:
                    g["local"][term] = 1.0
                    notes.append(f"micro: SE share not rewarded per UAV: add {term} = 1")
            if micro["per_misaligned"]:
                term = next((t for t in ("P_C_F", "P_F", "P_pos") if _has(g, t)), None)
                if term is None:
                    g["local"]["P_C_F"] = -1.0
                    notes.append("micro: position error not penalised per UAV: add P_C_F = -1")
                else:
                    _scale(g, term, 1.3)
                    notes.append(f"micro: position error not penalised per UAV: {term} x1.3")
        for logic in [f for f in fb.get("logic") or () if not f["passed"]]:
            culprit = next((c.split(":", 1)[1] for c in logic["culprits"]
                            if c.split(":", 1)[1] in TERMS and _has(g, c.split(":", 1)[1])), None)
            if culprit is not None and culprit != "S_dl":
                _scale(g, culprit, 0.5)
                notes.append(f"RLAC failure of {logic['name']}: {culprit} favoured the poor episode: x0.5")
        if not notes:
            _scale(g, "S_dl", 1.1)
            notes.append("no issue flagged: refine the SE weight (x1.1)")
        return g, notes

    @staticmethod
    def _repair(failed: Mapping[str, Any]) -> tuple[Genome, list[str]] | None:
        genome = parse_weights(failed["code"])
        if genome is None:
            return None
        notes = []
        for c in failed["culprits"]:
            term = c.split(":", 1)[1]
            if term in TERMS and term != "S_dl" and _has(genome, term):
                _scale(genome, term, 0.5)
                notes.append(f"repair RLAC-failed {failed['name']}: {term} x0.5")
                break
        _scale(genome, "S_dl", 1.2)
        notes.append(f"repair RLAC-failed {failed['name']}: S_dl x1.2 (the task metric orders well above poor)")
        return genome, notes

    def propose(self, request: DesignRequest) -> DesignReply:
        c = request.candidate_index
        rng = np.random.default_rng([request.seed, request.round_index, c])
        fb = request.feedback or {}
        base = fb.get("base")
        if request.round_index == 0 or base is None:
            genome = copy.deepcopy(PLANNER_GENOMES[c % len(PLANNER_GENOMES)])
            notes = [f"planner template {c % len(PLANNER_GENOMES)}"]
            # a later round with nothing to build on restarts from the templates, jittered so that it
            # does not repeat the initial round
            jitter = c >= len(PLANNER_GENOMES) or request.round_index > 0
        else:
            start = parse_weights(base["code"]) or copy.deepcopy(PLANNER_GENOMES[0])
            genome, notes = self._edit(start, fb)
            jitter = c >= 3
            failed = [f for f in fb.get("logic") or () if not f["passed"]]
            if c == 1:
                _scale(genome, "S_dl", 1.25)
                notes.append("variant: team objective S_dl x1.25")
            elif c == 2:
                repaired = self._repair(failed[0]) if failed else None
                if repaired is not None:
                    genome, notes = repaired
                elif _has(genome, "P_interf"):
                    _scale(genome, "P_interf", 1.5)
                    notes.append("variant: P_interf x1.5")
                else:
                    genome["global"]["P_interf"] = -0.5
                    notes.append("variant: add global interference penalty P_interf = -0.5")
        if jitter:
            _jitter(genome, rng, 0.2)
            notes.append("deterministic weight jitter (lognormal, sigma 0.2)")
        # never propose a reward that was already trained: a revision of R_opt that did not beat it would
        # otherwise come back unchanged, round after round. Escalate the exploration instead.
        tried = {_key(g) for g in (parse_weights(code) for code in fb.get("tried", ())) if g is not None}
        sigma = 0.2 * (1 + int(fb.get("stagnation", 0)))
        retried = False
        for _ in range(20):
            if _key(genome) not in tried:
                break
            _jitter(genome, rng, sigma)
            retried = True
        else:
            raise RuntimeError("offline designer: no untried reward found after 20 perturbations")
        if retried:
            notes.append(f"the edited reward was already trained: weights jittered (lognormal, sigma {sigma:.1f})")
        code = render_reward(genome, tuple(notes))
        text = ("Offline designer (rule-based, not an LLM).\nEdits: " + "; ".join(notes) +
                f"\n```python\n{code}```\n")
        return DesignReply(text=text, finish_reason="stop", designer=self.name, model="offline-rules",
                           is_llm=False, notes=tuple(notes))
