"""The reward-evolution runs the ablation and efficiency experiments share (resumable, cached)."""

from __future__ import annotations

import dataclasses
from typing import Any

from lere.experiments.core import ReproContext

__all__ = ["VARIANTS", "FAMILY", "evolution_run", "evolved_rewards", "retrained_jobs", "round_best_metrics",
           "best_metrics"]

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


# variant -> the name its best reward's policies carry once retrained at the main budget
FAMILY: dict[str, str] = {"LERE": "LERE-ours", "EUREKA": "EUREKA-ours", "w/o Macro": "w/o Macro",
                          "w/o Micro": "w/o Micro", "w/o Logic": "w/o Logic", "w/o Context": "w/o Context"}


def evolved_rewards(ctx: ReproContext, variants: tuple[str, ...]) -> dict[str, str]:
    """The best reward code (R_opt) each evolution variant found, by family name (:data:`FAMILY`); a variant
    whose run trained no candidate has none."""
    out = {}
    for variant in variants:
        result = evolution_run(ctx, variant)
        if result.best_code is not None:
            out[FAMILY[variant]] = result.best_code
    return out


def retrained_jobs(ctx: ReproContext, rewards: dict[str, str], motions: tuple[str, ...]) -> dict:
    """(family, motion, seed) -> the main-budget training job of each evolved reward: the same budget, training
    seeds and test seeds as the paper's rewards' jobs (a comparison between them is then a claim)."""
    return {(family, motion, seed): ctx.job(f"{family}-{motion.upper()}-N6-s{seed}", code, motion, seed)
            for family, code in rewards.items() for motion in motions for seed in ctx.preset.seeds}


def round_best_metrics(result: Any) -> list[dict[str, float] | None]:
    """R_i*'s test S_ep / PER_ep per round (initial round first); None where a round trained nothing."""
    return [None if best is None else {"S_ep": float(best["S_ep"]), "PER_ep": float(best["PER_ep"])}
            for best in result.per_round_best]


def best_metrics(result: Any) -> dict[str, float] | None:
    """Test S_ep / PER_ep of the historical best reward R_opt (None when no candidate ever trained)."""
    if not result.best_metrics:
        return None
    return {"S_ep": float(result.best_metrics["S_ep"]), "PER_ep": float(result.best_metrics["PER_ep"])}
