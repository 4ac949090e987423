"""Evolve hybrid rewards with LERE or the EUREKA baseline; prints R_opt and where its trained policy is.

LERE is Algorithm 2: planner, RLAC screening, parallel MADDPG, macro/micro/logic feedback, history context.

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
config and seed (only --device and --no-progress may be given with it). Writes ``result.json``,
``report.md`` and ``R_opt.py`` in the run. Exit status 1 when no candidate trained or the run failed
(an LLM endpoint that never answered: resume once it is up), 130 after Ctrl-C (resume as well).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from lere.cli import (EXIT_INTERRUPTED, UsageError, add_common_arguments, add_designer_arguments,
                      add_layout_arguments, check_backend_and_key, check_device, configured, designer_changes,
                      seed_of)
from lere.config import FLIGHT_PROFILES
from lere.presets import PRESET_NAMES

_OVERRIDES = ("method", "designer", "base_url", "model", "preset", "backend", "address", "workers", "iterations",
              "candidates", "train_episodes", "motion", "relabel", "no_macro", "no_micro", "no_logic", "no_context",
              "config", "seed", "out", "flight_profile", "ue_layout", "layout_seed")


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}%"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from lere.config import EvolutionConfig

    d = EvolutionConfig()
    add_common_arguments(parser, out_help="the evolution run directory to write (required unless --resume)")
    parser.add_argument("--method", choices=("lere", "eureka"), default=None,
                        help=f"reward-design method (default: evolution.method, {d.method})")
    add_designer_arguments(parser)
    parser.add_argument("--preset", choices=PRESET_NAMES, default=None,
                        help="budget preset applied on top of --config (default: none)")
    parser.add_argument("--resume", metavar="RUN", default=None, help="continue the evolution run in RUN")
    parser.add_argument("--backend", choices=("local", "ray"), default=None,
                        help=f"training backend (default: evolution.backend, {d.backend})")
    parser.add_argument("--address", default=None, help="Ray cluster address (backend ray; default: a local Ray)")
    parser.add_argument("--workers", type=int, default=None,
                        help=f"parallel training jobs (default: evolution.workers, {d.workers})")
    parser.add_argument("--iterations", type=int, default=None,
                        help=f"evolution rounds after the initial one (default {d.iterations}; eureka "
                             f"{d.eureka_iterations})")
    parser.add_argument("--candidates", type=int, default=None,
                        help=f"reward candidates per round (default {d.candidates}; eureka {d.eureka_candidates})")
    parser.add_argument("--train-episodes", type=int, default=None,
                        help=f"MADDPG episodes per candidate (default: evolution.train_episodes, {d.train_episodes})")
    parser.add_argument("--motion", choices=("fm", "im"), default=None,
                        help=f"execution model (default: evolution.motion, {d.motion})")
    parser.add_argument("--device", default="cpu", help="torch device candidates train on: cpu or cuda (default cpu)")
    parser.add_argument("--flight-profile", choices=tuple(FLIGHT_PROFILES), default=None,
                        help="flight-controller profile (default: the config's, else paper)")
    add_layout_arguments(parser)
    for kind in ("macro", "micro", "logic", "context"):
        parser.add_argument(f"--no-{kind}", action="store_true", help=f"ablation: disable {kind} "
                            + ("(history context across rounds)" if kind == "context" else "feedback"))
    parser.add_argument("--relabel", action="store_true",
                        help="candidates of a round share transitions relabelled under each reward (faster; the "
                             "paper trains each candidate independently, the default)")


def _config(args: argparse.Namespace):
    from lere.evolution.presets import apply_evolve_preset

    config = configured(args)
    if args.preset is not None:
        config = apply_evolve_preset(config, args.preset)
    evo = config.evolution
    method = args.method or evo.method
    changes = {"method": method, **designer_changes(args)}
    for flag, key in (("backend", "backend"), ("address", "address"), ("workers", "workers"),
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
    return dataclasses.replace(config, evolution=dataclasses.replace(evo, **changes))


def run(args: argparse.Namespace) -> int:
    from lere.config import load_config
    from lere.evolution import run_eureka, run_lere
    from lere.evolution.report import tied_text

    check_device(args.device)
    if args.resume is not None:
        given = [f"--{k.replace('_', '-')}" for k in _OVERRIDES if getattr(args, k) not in (None, False)]
        if given:
            raise UsageError(f"--resume continues a run with its stored config and seed; drop {', '.join(given)}")
        out = Path(args.resume)
        if not (out / "run.json").is_file():
            raise UsageError(f"--resume {str(out)!r} holds no evolution run (no run.json)")
        config = load_config(out / "config.toml")
        seed = int(json.loads((out / "run.json").read_text(encoding="utf-8"))["seed"])
        resume = True
    else:
        if args.out is None:
            raise UsageError("--out DIR is required (or --resume RUN)")
        out = Path(args.out)
        if (out / "run.json").is_file():  # the loop's own refusal speaks of resume=True
            from lere.evolution.records import RUN_FORMAT

            try:
                is_evolution = json.loads((out / "run.json").read_text(encoding="utf-8")).get("format") == RUN_FORMAT
            except (ValueError, AttributeError):  # unreadable: not ours to continue either
                is_evolution = False
            if not is_evolution:
                raise UsageError(f"--out {str(out)!r} holds another kind of run (run.json); choose another --out")
            raise UsageError(f"--out {str(out)!r} already holds an evolution run: continue it with "
                             f"`lere evolve --resume {out}` or choose another --out")
        config, seed, resume = _config(args), seed_of(args), False
    check_backend_and_key(config)
    runner = run_eureka if config.evolution.method == "eureka" else run_lere
    try:
        result = runner(config, out, seed=seed, resume=resume, progress=not args.no_progress, device=args.device)
    except KeyboardInterrupt:
        if not (out / "run.json").is_file():  # stopped before the run directory existed
            raise
        print(f"lere evolve: interrupted; finished steps are kept: resume with `lere evolve --resume {out}`",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    a = result.accounting
    print(f"{result.method.upper()} evolution ({a['designer']}): {result.status}")
    for b in result.per_round_best:
        if b is not None:
            tie = f"  ({tied_text(b['tied_with'], b.get('updates'))})" if b["tied_with"] else ""
            print(f"  round {b['round']}: {b['name']}  S_ep {b['S_ep']:.4g} bit/s/Hz  PER_ep {b['PER_ep']:.4g}{tie}")
    print(f"  queries {a['llm_queries']}, tokens {a['total_tokens']}, executability "
          f"{_pct(a['executability_rate'])}, RLAC pass "
          f"{_pct(a['rlac_pass_rate'])}, "
          f"wall {a['wall_s']:.1f} s")
    if result.status == "failed":
        print(f"lere evolve: failed: {result.error}\n  report: {out / 'report.md'}; resume with "
              f"`lere evolve --resume {out}` once the endpoint answers", file=sys.stderr)
        return 1
    if result.best_code is None:
        print("  no candidate trained: no R_opt", file=sys.stderr)
        return 1
    print(f"R_opt = {result.best_name}: {out / 'R_opt.py'}; policy: {result.best_policy_dir}")
    return 0
