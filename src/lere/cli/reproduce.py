"""Regenerate every table and figure of the paper's experiments and write report.md / report.html.

The report sets our numbers beside the paper's. Finished experiments are kept in OUT/experiments/,
so an interrupted run continues where it stopped when given the same --out. Examples::

    lere reproduce --preset quick --out reproduce-quick          # < 20 min on a 2-core laptop
    lere reproduce --preset paper --out reproduce-paper          # paper scale, resumable
    lere reproduce --preset smoke --only cross_eval --out /tmp/r # one experiment, tiny budget
"""

from __future__ import annotations

import argparse
import sys

from lere.cli import EXIT_INTERRUPTED, add_common_arguments, add_layout_arguments, configured, seed_of
from lere.config import FLIGHT_PROFILES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser, out_help="output directory (default reproduce-PRESET)")
    parser.add_argument("--preset", default="quick", choices=("smoke", "quick", "paper"),
                        help="budget: smoke (CI, minutes), quick (< 20 min, the default), paper (full scale)")
    parser.add_argument("--only", nargs="+", metavar="EXPERIMENT", default=None,
                        help="run only these experiments (flight_errors, convergence, antennas, cross_eval, "
                             "trajectories, ablation, efficiency, transfer, oracle; default: all)")
    parser.add_argument("--flight-profile", choices=tuple(FLIGHT_PROFILES), default=None,
                        help="flight-controller profile of the learning experiments (default: the config's, else "
                             "paper); the flight-error study always reports both")
    add_layout_arguments(parser)
    parser.add_argument("--force", action="store_true", help="start anew in an --out that holds another run")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from lere.experiments import reproduce

    out = Path(args.out or f"reproduce-{args.preset}")
    try:
        reproduce(preset=args.preset, out=out, only=args.only, config=configured(args), seed=seed_of(args),
                  progress=not args.no_progress, force=args.force)
    except KeyboardInterrupt:
        print(f"lere reproduce: interrupted; finished experiments are kept in {out / 'experiments'}: run the same "
              "command again to continue", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"report: {out / 'report.md'} and {out / 'report.html'}")
    return 0
