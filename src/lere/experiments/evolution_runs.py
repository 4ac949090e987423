"""The reward-evolution runs the ablation and efficiency experiments share (resumable, cached)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from lere.experiments.core import ReproContext

__all__ = ["VARIANTS", "evolution_run", "round_best_metrics", "best_metrics", "best_sample"]

# variant -> (method, EvolutionConfig switches turned off)
VARIANTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "LERE": ("lere", ()),
    "w/o Macro": ("lere", ("macro",)),
    "w/o Micro": ("lere", ("micro",)),
    "w/o Logic": ("lere", ("logic",)),
    "w/o Context": ("lere", ("context",)),
    "EUREKA": ("eureka", ()),
}


def evolution_run(ctx: ReproContext, variant: str) -> Any:
    """Run (or resume, or load) one evolution variant; returns the engine's ``EvolutionResult``."""
    from lere.evolution import run_eureka, run_lere
    from lere.evolution.bank import collect_bank

    method, disabled = VARIANTS[variant]
    p = ctx.preset
    cfg = ctx.config(episodes=p.evolution_episodes)
    evo = dataclasses.replace(
        cfg.evolution, method=method, motion="fm", iterations=p.lere_iterations, candidates=p.lere_candidates,
        eureka_iterations=p.eureka_iterations, eureka_candidates=p.eureka_candidates,
        train_episodes=p.evolution_episodes, eval_episodes=p.eval_episodes, workers=p.workers, backend=ctx.backend,
        address=ctx.address, **{switch: False for switch in disabled})
    cfg = dataclasses.replace(cfg, evolution=evo)
    out = ctx.out / "evolution" / variant.replace("/", "").replace(" ", "_").lower()
    if method == "eureka":
        return run_eureka(cfg, out, seed=ctx.seed, resume=out.exists(), progress=ctx.progress)
    # Every LERE variant screens on the same scenario: collect its RLAC bank once (cached on disk).
    bank = collect_bank(cfg, ctx.out / "evolution" / "bank", seed=ctx.seed, progress=ctx.progress)
    return run_lere(cfg, out, seed=ctx.seed, resume=out.exists(), progress=ctx.progress, bank=bank)


def round_best_metrics(result: Any) -> list[dict[str, float] | None]:
    """R_i*'s test S_ep / PER_ep per round (initial round first); None where a round trained nothing."""
    return [None if best is None else {"S_ep": float(best["S_ep"]), "PER_ep": float(best["PER_ep"])}
            for best in result.per_round_best]


def best_metrics(result: Any) -> dict[str, float] | None:
    """Test S_ep / PER_ep of the historical best reward R_opt (None when no candidate ever trained)."""
    if not result.best_metrics:
        return None
    return {"S_ep": float(result.best_metrics["S_ep"]), "PER_ep": float(result.best_metrics["PER_ep"])}


def best_sample(result: Any) -> dict[str, Any] | None:
    """R_opt's per-test-seed S_ep (a claims ``samples`` entry), read from its candidate's stored outcome
    and the run's stored config (whose test seeds every candidate shares); None when no candidate
    trained or the outcome holds no per-seed values."""
    from lere.config import load_config

    if result.best_policy_dir is None:
        return None
    path = Path(result.best_policy_dir).parent / "result.json"  # the candidate's outcome beside its policy
    if not path.is_file():
        return None
    values = json.loads(path.read_text(encoding="utf-8")).get("S_ep_all")
    cfg = load_config(Path(result.out) / "config.toml")
    first = cfg.maddpg.eval_seed
    if values is None or len(values) != cfg.evolution.eval_episodes:
        return None
    return {"test_seeds": list(range(first, first + len(values))), "S_ep": [list(values)]}
