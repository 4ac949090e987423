"""Evolve hybrid rewards with LERE (Algorithm 2: planner, RLAC screening, parallel MADDPG, macro/micro/logic
feedback, history context) or the EUREKA baseline; prints R_opt and where its trained policy is.

Examples::

    lere evolve --preset smoke --out runs/evolve-smoke                 # offline designer (not an LLM)
    OPENAI_API_KEY=... lere evolve --designer openai --model gpt-5.4 --out runs/lere
    lere evolve --designer openai --base-url http://127.0.0.1:8000/v1 --model qwen --out runs/lere-local
    lere evolve --method eureka --preset quick --out runs/eureka        # 16 x (1+5) unless overridden
    lere evolve --no-micro --preset quick --out runs/wo-micro           # ablations: --no-macro/-micro/-logic/-context
    lere evolve --resume runs/lere                                      # continue a killed run

The config file (``--config``) is the source of truth; ``--preset`` then flags override it. For
``--method eureka``, ``--iterations`` / ``--candidates`` set ``eureka_iterations`` /
``eureka_candidates`` (defaults 5 and 16). ``--resume RUN`` continues RUN with its stored
config and seed (no other flags). Writes ``result.json``, ``report.md`` and ``R_opt.py`` in the run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from lere.cli import add_common_arguments
from lere.config import FLIGHT_PROFILES

_OVERRIDES = ("method", "designer", "base_url", "model", "preset", "backend", "address", "workers", "iterations",
              "candidates", "train_episodes", "motion", "relabel", "no_macro", "no_micro", "no_logic", "no_context", "config")
_OVERRIDES += ("flight_profile",)


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}%"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser)
    parser.add_argument("--method", choices=("lere", "eureka"), default=None, help="reward-design method")
    parser.add_argument("--designer", choices=("offline", "openai"), default=None,
                        help="who writes reward code (offline: deterministic rules, not an LLM)")
    parser.add_argument("--base-url", default=None, help="OpenAI-compatible endpoint (key from OPENAI_API_KEY)")
    parser.add_argument("--model", default=None, help="chat model name")
    parser.add_argument("--preset", choices=("smoke", "quick", "paper"), default=None, help="budget preset")
    parser.add_argument("--resume", metavar="RUN", default=None, help="continue the evolution run in RUN")
    parser.add_argument("--backend", choices=("local", "ray"), default=None, help="training backend")
    parser.add_argument("--address", default=None, help="Ray cluster address (backend ray)")
    parser.add_argument("--workers", type=int, default=None, help="parallel training jobs")
    parser.add_argument("--iterations", type=int, default=None, help="evolution rounds after the initial one")
    parser.add_argument("--candidates", type=int, default=None, help="reward candidates per round")
    parser.add_argument("--train-episodes", type=int, default=None, help="MADDPG episodes per candidate")
    parser.add_argument("--motion", choices=("fm", "im"), default=None, help="execution model (default fm)")
    parser.add_argument("--flight-profile", choices=tuple(FLIGHT_PROFILES), default=None,
                        help="flight-controller profile (default: the config's, else paper)")
    for kind in ("macro", "micro", "logic", "context"):
        parser.add_argument(f"--no-{kind}", action="store_true", help=f"ablation: disable {kind} "
                            + ("(history context across rounds)" if kind == "context" else "feedback"))
    parser.add_argument("--relabel", action="store_true",
                        help="candidates of a round share transitions relabelled under each reward (faster; the "
                             "paper trains each candidate independently, the default)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def _config(args: argparse.Namespace):
    from lere.config import apply_flight_profile, load_config
    from lere.evolution.presets import apply_evolve_preset

    config = apply_flight_profile(load_config(args.config), args.flight_profile)
    if args.preset is not None:
        config = apply_evolve_preset(config, args.preset)
    evo = config.evolution
    method = args.method or evo.method
    changes = {"method": method}
    for flag, key in (("designer", "designer"), ("base_url", "base_url"), ("model", "model"),
                      ("backend", "backend"), ("address", "address"), ("workers", "workers"),
                      ("train_episodes", "train_episodes"), ("motion", "motion")):
        if getattr(args, flag) is not None:
            changes[key] = getattr(args, flag)
    if args.iterations is not None:
        changes["eureka_iterations" if method == "eureka" else "iterations"] = args.iterations
    if args.candidates is not None:
        changes["eureka_candidates" if method == "eureka" else "candidates"] = args.candidates
    for kind in ("macro", "micro", "logic", "context"):
        if getattr(args, f"no_{kind}"):
            changes[kind] = False
    if args.relabel:
        changes["relabel"] = True
    if args.base_url and "designer" not in changes:
        changes["designer"] = "openai"
    return dataclasses.replace(config, evolution=dataclasses.replace(evo, **changes))


def run(args: argparse.Namespace) -> int:
    from lere.config import load_config
    from lere.evolution import run_eureka, run_lere

    if args.resume is not None:
        given = [f"--{k.replace('_', '-')}" for k in _OVERRIDES if getattr(args, k) not in (None, False)]
        if given or args.out is not None:
            raise ValueError(f"--resume continues a run with its stored config and seed; drop {given or ['--out']}")
        out = Path(args.resume)
        if not (out / "run.json").is_file():
            raise FileNotFoundError(f"{str(out)!r} holds no evolution run (no run.json)")
        config = load_config(out / "config.toml")
        seed = int(json.loads((out / "run.json").read_text(encoding="utf-8"))["seed"])
        resume = True
    else:
        if args.out is None:
            raise ValueError("--out DIR is required (or --resume RUN)")
        config, out, seed, resume = _config(args), Path(args.out), args.seed, False
    runner = run_eureka if config.evolution.method == "eureka" else run_lere
    result = runner(config, out, seed=seed, resume=resume, progress=not args.quiet)
    a = result.accounting
    print(f"{result.method.upper()} evolution ({a['designer']}): {result.status}")
    for b in result.per_round_best:
        if b is not None:
            print(f"  round {b['round']}: {b['name']}  S_ep {b['S_ep']:.4g} bit/s/Hz  PER_ep {b['PER_ep']:.4g}")
    print(f"  queries {a['llm_queries']}, tokens {a['total_tokens']}, executability "
          f"{_pct(a['executability_rate'])}, RLAC pass "
          f"{_pct(a['rlac_pass_rate'])}, "
          f"wall {a['wall_s']:.1f} s")
    if result.best_code is None:
        print("  no candidate trained: no R_opt", file=sys.stderr)
        return 1
    print(f"R_opt = {result.best_name}: {out / 'R_opt.py'}; policy: {result.best_policy_dir}")
    return 0
