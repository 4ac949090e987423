"""Regenerate every table and figure of the paper's experiments and write report.md / report.html.

The report sets our numbers beside the paper's. Finished experiments are kept in OUT/layout_<seed>/experiments/
(and OUT/episode/, OUT/experiments/ for the flight study), so an interrupted run continues where it stopped when
given the same --out. Examples::

    lere reproduce --preset quick --out reproduce-quick          # 14-29 min on 2 cores (docs/results/quick)
    lere reproduce --preset paper --out reproduce-paper          # paper scale, resumable
    lere reproduce --preset smoke --only cross_eval --out /tmp/r # one experiment, tiny budget
    lere reproduce --designer openai --base-url http://127.0.0.1:8000/v1 --model qwen --out reproduce-llm
    lere reproduce --preset paper --backend ray --address HOST:6379 # training jobs on a Ray cluster

With the default --ue-layout fixed, every experiment but the flight study runs once per fixed user layout
(the preset's layout seeds, or --layout-seeds) in OUT/layout_<seed>/, each with its own report, and OUT/report.md
pools them; Table cross_eval also runs with a new layout every episode (OUT/episode/, "beyond the paper").

The report opens with the paper's claims, each with the paper's figure, ours with its 95 % interval and a
verdict computed from the intervals (also in OUT/summary.json). The reward-evolution experiments (ablation,
efficiency) use the offline designer (not an LLM) unless --designer openai (or --base-url) points them at an
OpenAI-compatible endpoint; the efficiency table then counts the queries and tokens those runs sent.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from lere.cli import (EXIT_INTERRUPTED, UsageError, add_common_arguments, add_designer_arguments, at_least,
                      check_backend_and_key, configured, designer_changes, seed_of)
from lere.config import FLIGHT_PROFILES
from lere.experiments.presets import PRESETS

EXPERIMENTS = ("flight_errors", "convergence", "antennas", "cross_eval", "trajectories", "ablation", "efficiency",
               "transfer", "oracle", "imfm")
"""the keys of lere.experiments.reproduce.EXPERIMENTS (a test holds them equal), spelled here so that --help
imports no experiment"""
from lere.interrupts import caused_by_ctrl_c


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser, out_required=True, out_help="output directory (a rerun with the same --out "
                                                             "continues it)")
    parser.add_argument("--preset", default="quick", choices=tuple(PRESETS),
                        help="budget: smoke (CI, minutes), quick (the default; its committed run, docs/results/quick, "
                             "took 13 min 37 s wall on 2 cores), standard (every claim on 3 layouts x 3 seeds, "
                             "an estimated 3.5 h on 2 cores), paper (full scale, hours to days)")
    parser.add_argument("--only", nargs="+", metavar="EXPERIMENT", default=None, choices=EXPERIMENTS,
                        help=f"run only these experiments ({', '.join(EXPERIMENTS)}; default: all but imfm)")
    parser.add_argument("--flight-profile", choices=tuple(FLIGHT_PROFILES), default=None,
                        help="flight-controller profile of the learning experiments (default: the config's, else "
                             "paper); the flight-error study always reports both")
    parser.add_argument("--ue-layout", choices=("fixed", "episode"), default="fixed",
                        help="user layouts: fixed (the paper's reading, the default: each experiment once per layout "
                             "seed, one layout kept for training and testing, pooled in the report, plus Table "
                             "cross_eval with a new layout every episode beyond the paper) or episode (only that)")
    parser.add_argument("--layout-seeds", type=int, nargs="+", default=None, metavar="N",
                        help="seeds of the fixed layouts (default: the preset's; smoke and quick 0, standard and "
                             "paper 0 1 2)")
    add_designer_arguments(parser)
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="where training jobs run: local processes (the preset's worker count) or Ray tasks "
                             "(the optional extra: pip install 'lere[ray]'); results do not depend on it")
    parser.add_argument("--address", default="", help="Ray cluster address (backend ray; default: a local Ray)")
    parser.add_argument("--workers", type=int, default=None,
                        help="training jobs at once (default: the preset's, 2)")
    parser.add_argument("--force", action="store_true", help="start anew in an --out that holds another run")


def with_designer(args: argparse.Namespace):
    """``--config`` with the scenario and designer flags applied."""
    config = configured(args)
    return dataclasses.replace(config, evolution=dataclasses.replace(config.evolution, **designer_changes(args)))


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from lere.experiments import reproduce

    at_least("--workers", args.workers)
    if args.layout_seeds is not None and (len(set(args.layout_seeds)) != len(args.layout_seeds)
                                          or min(args.layout_seeds) < 0):
        raise UsageError(f"--layout-seeds must be distinct and >= 0, got {' '.join(map(str, args.layout_seeds))}")
    config = with_designer(args)
    check_backend_and_key(config, args.backend)
    out = Path(args.out)
    try:
        reproduce(preset=args.preset, out=out, only=args.only, config=config, seed=seed_of(args),
                  progress=not args.no_progress, force=args.force, backend=args.backend, address=args.address,
                  workers=args.workers, ue_layout=args.ue_layout, layout_seeds=args.layout_seeds)
    except (KeyboardInterrupt, SystemError) as exc:
        if not caused_by_ctrl_c(exc):  # a Ctrl-C inside a compiled call arrives as a SystemError (lere.interrupts)
            raise
        print(f"lere reproduce: interrupted; finished experiments are kept under {out}: run the same command again "
              "to continue", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"report: {out / 'report.md'} and {out / 'report.html'}")
    return 0
